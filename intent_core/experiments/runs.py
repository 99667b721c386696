"""Train and evaluate on labelled recordings: what the CLI, the jobs and the Models page run.

Labels come from the automatic pipeline with each location's roadmap, or from labels CSV files
(for example corrected ones exported from the Review page), per recording.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Final

import numpy as np
import pandas as pd

from intent_core import __version__
from intent_core.constants import STATUS_AUTO
from intent_core.data import Recording, RecordingMeta, adapter_for, find_recording, load_source
from intent_core.data.resample import resample_labels, resample_recording
from intent_core.errors import IntentError
from intent_core.fileio import atomic_write_text, check_output_name, require_empty_folder, staged_folder
from intent_core.labelling import read_labels_csv
from intent_core.labelling.cache import label_recording_cached
from intent_core.model.checkpoint import CURVES_FILE, METRICS_FILE, IntentModel, with_trees
from intent_core.model.distill import distilled_targets
from intent_core.model.fitted_baselines import NETWORKS_ALONE, BaselinesFileError, FittedBaselines, FittedTrees
from intent_core.model.junction import with_junction_columns
from intent_core.model.metrics import classification_metrics
from intent_core.model.network import ModelConfig
from intent_core.model.noise import with_measurement_noise
from intent_core.model.settings import ModelSettings, TrainConfig, WindowConfig
from intent_core.model.training import BatchCallback, EpochCallback, train_model
from intent_core.model.windows import WindowSet, build_windows, split_train_val, undersample_majority
from intent_core.roadmap import Roadmap, find_roadmap_path, roadmap_filename
from intent_core.workspace import Workspace

MODEL_NAME_PATTERN: Final[str] = r"[A-Za-z0-9_-]+"
SPLITS_FILE: Final[str] = "splits.json"


LABELS_STORE: Final[str] = "store"
LABELS_AUTO: Final[str] = "auto"
LABEL_SOURCES: Final[tuple[str, ...]] = (LABELS_STORE, LABELS_AUTO)
AUTOMATIC_LABELS: Final[str] = "automatic (RLA, GTL, VFA)"


@dataclass
class DataSpec:
    """Where recordings and their labels come from."""

    data_dir: Path
    roadmaps: list[Path] = field(default_factory=list)
    labels_csvs: list[Path] = field(default_factory=list)
    workspace: Workspace | Path | str | None = None
    dataset: str | None = None
    """The adapter's name; None detects it from ``data_dir``."""
    label_source: str = LABELS_STORE
    """Where the labels of recordings no labels CSV covers come from: ``store`` (the default: the
    reviewed decisions of the workspace's label store first, automatic labels for the rest and
    for recordings it holds no decision on) or ``auto`` (the pipeline's alone)."""
    store_decisions: dict[int, int] = field(default_factory=dict, init=False, repr=False, compare=False)
    """Reviewed decisions taken per recording by :meth:`labelled` (for the provenance)."""

    def __post_init__(self) -> None:
        self.data_dir = Path(self.data_dir)
        self.roadmaps = [Path(p) for p in self.roadmaps]
        self.labels_csvs = [Path(p) for p in self.labels_csvs]
        if not isinstance(self.workspace, Workspace):
            self.workspace = Workspace.resolve(self.workspace)
        if self.label_source not in LABEL_SOURCES:
            raise IntentError(
                f"Unknown label source {self.label_source!r} (expected one of {', '.join(LABEL_SOURCES)}, or labels CSV files)."
            )

    def _stored_labels(self, recording_ids: Sequence[int]) -> dict[int, pd.DataFrame]:
        """The label store's tables of the recordings it holds human decisions on, by recording
        (none for ``auto``, or without a store)."""
        path = self.space.store_path
        if self.label_source == LABELS_AUTO or not path.is_file():
            return {}
        from intent_core.store import LabelStore

        store = LabelStore(path, self.dataset_name)
        tables = {int(rid): store.labels(int(rid)) for rid in recording_ids}
        return {rid: table for rid, table in tables.items() if (table["status"] != STATUS_AUTO).any()}

    @property
    def space(self) -> Workspace:
        """The workspace (always a :class:`Workspace` after construction)."""
        assert isinstance(self.workspace, Workspace)
        return self.workspace

    @property
    def dataset_name(self) -> str:
        """The dataset's registry name, given or detected from the folder."""
        return self.dataset or adapter_for(self.data_dir).name

    def roadmap_path_for(self, location_id: int) -> Path:
        """The roadmap file of a location: a given --roadmap of that location, else the usual lookup."""
        for path in self.roadmaps:
            if Roadmap.load(path).location_id == location_id:
                return Path(path)
        found = find_roadmap_path(location_id, self.data_dir, self.space, self.dataset_name)
        if found is None:
            given = f" (given: {', '.join(str(p) for p in self.roadmaps)})" if self.roadmaps else ""
            raise IntentError(
                f"No roadmap for location {location_id}{given}: pass --roadmap FILE or add {roadmap_filename(location_id)} to {self.data_dir}."
            )
        return found

    def roadmap_for(self, location_id: int) -> Roadmap:
        """The roadmap of a location (see :meth:`roadmap_path_for`)."""
        return Roadmap.load(self.roadmap_path_for(location_id))

    def junction_roadmap_for(self, recording: Recording) -> Roadmap:
        """The roadmap junction-relative inputs read for ``recording``; one sentence when it has none."""
        try:
            return self.roadmap_for(recording.location_id)
        except IntentError as error:
            raise IntentError(
                f"Recording {recording.recording_id:02d}: the model reads the junction from its location's roadmap, and {error}"
            ) from None

    def csv_labels(self) -> pd.DataFrame | None:
        """Every given labels CSV as one labels table, or None without any."""
        if not self.labels_csvs:
            return None
        return pd.concat([read_labels_csv(path) for path in self.labels_csvs], ignore_index=True)

    def meta_of(self, recording_id: int) -> RecordingMeta:
        """A recording's meta alone (no tracks are read)."""
        source = find_recording(self.data_dir, recording_id, self.dataset)
        return adapter_for(self.data_dir, self.dataset).read_meta(source)

    def frame_rate_of(self, recording_id: int) -> float:
        """A recording's frame rate, from its meta alone."""
        return self.meta_of(recording_id).frame_rate_hz

    def labelled(
        self,
        recording_ids: Sequence[int],
        frame_rate_hz: float | None = None,
        junction: bool = False,
    ) -> list[tuple[Recording, pd.DataFrame]]:
        """Each recording with its labels table (from a labels CSV when one covers it), resampled
        to ``frame_rate_hz`` when given and different (the labels' frames follow); with
        ``junction``, its tracks get the junction-relative columns of its location's roadmap."""
        from intent_core.store import overlay_decisions

        from_csv = self.csv_labels()
        stored = self._stored_labels(recording_ids)
        result = []
        for recording_id in recording_ids:
            source = find_recording(self.data_dir, recording_id, self.dataset)
            recording = load_source(source, self.space)
            if from_csv is not None and (from_csv["recordingId"] == recording.recording_id).any():
                labels = from_csv[from_csv["recordingId"] == recording.recording_id].reset_index(drop=True)
            else:
                # Through the workspace's label cache, the one the app's pages fill (by recording and
                # roadmap content): a later evaluate or training does not label the recording again.
                roadmap_path = self.roadmap_path_for(recording.location_id)
                labels = label_recording_cached(recording, source, roadmap_path, self.space.cache_dir).labels
                if recording.recording_id in stored:
                    labels, taken = overlay_decisions(labels, stored[recording.recording_id])
                    self.store_decisions[recording.recording_id] = taken
            if frame_rate_hz is not None and recording.meta.frame_rate_hz != frame_rate_hz:
                labels = resample_labels(labels, recording.meta.frame_rate_hz, frame_rate_hz)
                recording = resample_recording(recording, frame_rate_hz)
            if junction:
                recording = with_junction_columns(recording, self.junction_roadmap_for(recording))
            result.append((recording, labels))
        return result

    def training_labelled(
        self, recording_ids: Sequence[int], frame_rate_hz: float, junction: bool, training: TrainConfig
    ) -> list[tuple[Recording, pd.DataFrame]]:
        """The training recordings as :meth:`labelled` gives them and, with the training's
        ``measurement_noise``, each a second time as a tracker would have measured it (its
        errors drawn from the training's seed; same tracks, same labels), its junction columns
        measured on the measured tracks. Each recording is read and labelled once for both. A
        model trained on both reads exact recordings as well as one trained on them alone, and
        measured ones (every real recording) as well as one trained on measured ones (README,
        "Measured tracks, not exact ones")."""
        if training.measurement_noise <= 0:
            return self.labelled(recording_ids, frame_rate_hz, junction)
        recorded = self.labelled(recording_ids, frame_rate_hz)
        measured = [
            (with_measurement_noise(recording, training.measurement_noise, training.seed), labels) for recording, labels in recorded
        ]
        if not junction:
            return recorded + measured
        return [
            (with_junction_columns(recording, self.junction_roadmap_for(recording)), labels) for recording, labels in recorded + measured
        ]

    def provenance(self, labelled: list[tuple[Recording, pd.DataFrame]]) -> dict[str, Any]:
        """Where the labelled recordings came from: folder, locations, roadmaps (sha256), labels."""
        locations = sorted({recording.location_id for recording, _ in labelled})
        roadmaps = {}
        for location in locations:
            try:
                path = self.roadmap_path_for(location)
            except IntentError:
                continue  # labelled from a CSV only
            roadmaps[str(location)] = {"path": str(path), "sha256": _sha256(path)}
        return {
            "dataset": self.dataset_name,
            "data_dir": str(Path(self.data_dir).resolve()),
            "locations": {str(recording.recording_id): recording.location_id for recording, _ in labelled},
            "roadmaps": roadmaps,
            "label_source": self.label_source_record(),
        }

    def label_source_record(self) -> Any:
        """Where the labels :meth:`labelled` gave came from, for a model's provenance: the CSV
        files, the label store with the reviewed decisions it took (per recording, training and
        test alike), or the automatic labels."""
        if self.labels_csvs:
            return [{"path": str(p), "sha256": _sha256(Path(p))} for p in self.labels_csvs]
        if any(self.store_decisions.values()):
            from intent_core.rounds import ReviewRounds
            from intent_core.store import LabelStore

            return {
                "store": str(self.space.store_path),
                "decisions": sum(self.store_decisions.values()),
                "by_recording": {str(rid): n for rid, n in sorted(self.store_decisions.items())},
                # Of those, the tracks two annotators decided in a review round, and each round's kappa.
                "double_checked": ReviewRounds(LabelStore(self.space.store_path, self.dataset_name)).double_checked(
                    sorted(self.store_decisions)
                ),
                "rest": AUTOMATIC_LABELS,
            }
        return AUTOMATIC_LABELS


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def windows_of(labelled: list[tuple[Recording, pd.DataFrame]], window: WindowConfig) -> WindowSet:
    """All windows of labelled recordings, in one set."""
    return WindowSet.concat(
        [build_windows(recording, labels, window) for recording, labels in labelled], window.columns, window.window_frames
    )


@dataclass
class RunResult:
    """A trained model with its metrics, its epoch history and how long the run took."""

    model: IntentModel
    metrics: dict[str, Any]
    history: list[dict[str, Any]]
    seconds: float
    cancelled: bool = False


def _evaluation(model: IntentModel, windows: WindowSet) -> dict[str, Any]:
    return classification_metrics(windows.label, model.predict_raw(windows.features), windows.time_to_event_s)


def _evaluations(model: IntentModel, windows: WindowSet) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """The model's metrics on ``windows`` and, for a model with trees, a baselines entry
    ``networks``: its networks alone (what the trees add is the difference)."""
    networks, trees = model.predict_parts(windows.features)
    blended = classification_metrics(windows.label, model.blend(networks, trees), windows.time_to_event_s)
    if trees is None:
        return blended, {}
    return blended, {NETWORKS_ALONE: classification_metrics(windows.label, networks, windows.time_to_event_s)}


def train_and_evaluate(
    spec: DataSpec,
    train_ids: Sequence[int],
    test_ids: Sequence[int],
    settings: ModelSettings,
    out_dir: Path | None = None,
    on_epoch: EpochCallback | None = None,
    on_batch: BatchCallback | None = None,
    force: bool = False,
    preset: str | None = None,
) -> RunResult:
    """Windows from the training recordings (split into train/val), training, then metrics on the
    validation split and on the held-out test recordings, with the baselines. Saves to ``out_dir``
    (which must be empty unless ``force``; written whole or not at all)."""
    started = time.perf_counter()
    check_split(train_ids, test_ids)
    architecture, training = settings.architecture, settings.training
    if out_dir is not None:
        require_empty_folder(out_dir, force, "model")
    # The model's rate is its first training recording's; every other recording is resampled to it.
    window = settings.window.at_frame_rate(spec.frame_rate_of(train_ids[0]))
    train_labelled = spec.training_labelled(train_ids, window.frame_rate_hz, window.needs_roadmap, training)
    all_train = windows_of(train_labelled, window)
    test = windows_of(spec.labelled(test_ids, window.frame_rate_hz, junction=window.needs_roadmap), window)
    if len(all_train) == 0:
        raise IntentError(
            f"Recordings {', '.join(map(str, train_ids))} give no training windows (no straight/left/right track with an event frame)."
        )
    model_config = ModelConfig.of(architecture, window.input_names)
    location_of = {recording.recording_id: recording.location_id for recording, _ in train_labelled}
    # An ensemble's members differ in seed, hence in their train/val split, undersampling and
    # initialisation. The first member's split is the one reported (val, train, baselines).
    members: list[IntentModel] = []
    cancelled = False
    for offset in range(training.ensemble):
        member_training = replace(training, seed=training.seed + offset, ensemble=1, trees_weight=0.0)
        train_index, val_index = split_train_val(all_train, training.val_fraction, member_training.seed, training.split)
        member_train, member_val = all_train.subset(train_index), all_train.subset(val_index)
        if training.balance:
            member_train = member_train.subset(undersample_majority(member_train.label, member_training.seed))
        encoded_train = member_train.encoded(window)
        targets = distilled_targets(
            encoded_train.features,
            encoded_train.label,
            encoded_train.columns,
            encoded_train.recording_id,
            location_of,
            training.distill,
            member_training.seed,
        )
        trained_member = train_model(
            encoded_train, member_val.encoded(window), model_config, member_training, on_epoch=on_epoch, on_batch=on_batch, targets=targets
        )
        cancelled = cancelled or trained_member.cancelled
        if offset == 0:
            trained, train, val = trained_member, member_train, member_val
        elif trained_member.cancelled:
            break  # a half-trained member would only blur the others
        members.append(
            IntentModel(network=trained_member.model, window=window, standardiser=trained_member.standardiser, training=member_training)
        )
        if trained_member.cancelled:
            break
    info = {
        "data": {
            **spec.provenance(train_labelled[: len(train_ids)]),
            "train_recordings": list(map(int, train_ids)),
            "val": f"{training.val_fraction:.0%} of the training recordings' tracks (split {training.split}, seed {training.seed})",
            "test_recordings": list(map(int, test_ids)),
            "frame_rate_hz": window.frame_rate_hz,
            "windows": {"train": len(train), "val": len(val), "test": len(test)},
            "train_classes": train.class_counts(),
        },
        "preset": preset,
        "seed": training.seed,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "project_version": __version__,
    }
    baselines = FittedBaselines.fit(train, window, training.seed)  # kept with the model: evaluate scores them again
    trees = None
    if training.trees_weight > 0:
        # The model's own trees are its trees baseline where it has one on its inputs (the same fit):
        # the table's "trees on its inputs" is then exactly what the networks are blended with.
        trees = baselines.trees_on_inputs or FittedTrees.fit(train.encoded(window), training.seed)
    model = IntentModel(
        network=trained.model,
        window=window,
        standardiser=trained.standardiser,
        training=training,
        info=info,
        members=members[1:],
        trees=trees,
    )
    # The first member alone on its own split (with the trees, fitted on that split's training part).
    single = with_trees(members[0], trees, training.trees_weight) if model.members else model
    test_metrics, networks_metrics = _evaluations(model, test)
    metrics = {
        "test": test_metrics,
        "val": _evaluation(single, val),
        "train": {key: value for key, value in _evaluation(single, train).items() if key in ("n", "accuracy", "macro_f1", "loss")},
        "baselines": {**baselines.metrics(test, window), **networks_metrics},
        "epochs_run": len(trained.history),
        "stopped_early": trained.stopped_early,
        "cancelled": cancelled,
        "ensemble": 1 + len(model.members),
    }
    history = [vars(record) for record in trained.history]
    if out_dir is not None:
        with staged_folder(out_dir) as staging:
            model.save(staging, metrics=metrics, history=history)
            baselines.save(staging)
            plot_history(history, staging / CURVES_FILE)
    return RunResult(model=model, metrics=metrics, history=history, seconds=time.perf_counter() - started, cancelled=cancelled)


def model_data_notes(model: IntentModel, data_dir: Path | str, recordings: Sequence[Recording]) -> list[str]:
    """Plain sentences on what a model is applied to: recordings it was trained on, locations it
    never saw, data resampled to its rate, and a model too old to know its own data."""
    data = model.info.get("data", {})
    notes = []
    if "frame_rate_hz" not in data:
        notes.append("This model predates provenance records: frame rate assumed 25 Hz, training data unknown.")
    trained_dir = data.get("data_dir")
    same_folder = trained_dir is not None and Path(trained_dir).resolve() == Path(data_dir).resolve()
    trained = sorted(set(map(int, data.get("train_recordings", []))) & {r.recording_id for r in recordings}) if same_folder else []
    if trained:
        listed = ", ".join(f"{r:02d}" for r in trained)
        notes.append(f"Recording {listed} was used to train this model: its scores are not a held-out test.")
    seen = set(map(int, (data.get("locations") or {}).values()))
    unseen = sorted({r.location_id for r in recordings} - seen) if seen else []
    if unseen and model.window.needs_roadmap:
        notes.append(
            f"Location {', '.join(map(str, unseen))} was never seen in training: this model reads the junction from the roadmap, "
            "so its arrows are only as good as the roads drawn there (every arm's entry and exit road)."
        )
    elif unseen:
        notes.append(f"Location {', '.join(map(str, unseen))} was never seen in training: expect lower accuracy than on a known junction.")
    notes += sorted({w for r in recordings for w in r.warnings if w.startswith("Recorded at ")})
    return notes


def check_split(train_ids: Sequence[int], test_ids: Sequence[int]) -> None:
    """Training and test recordings must be disjoint: "test" metrics on training data mean nothing."""
    overlap = sorted(set(map(int, train_ids)) & set(map(int, test_ids)))
    if overlap:
        raise IntentError(
            f"Recording {', '.join(f'{r:02d}' for r in overlap)} is both a training and a test recording: test on held-out recordings only."
        )
    if not list(train_ids) or not list(test_ids):
        raise IntentError("Pick at least one training and one test recording.")


def evaluate_model(
    model: IntentModel,
    spec: DataSpec,
    test_ids: Sequence[int],
    on_stage: Callable[[str], None] | None = None,
    folder: Path | None = None,
) -> dict[str, Any]:
    """Test metrics of ``model`` on ``test_ids``, with its baselines: the ones saved in its
    ``folder`` at training (no training recording is read again), else fitted anew on the model's
    own training recordings when they can still be found (they are named in its config), and
    then saved there when the folder is the workspace's. ``on_stage`` hears each stage as it
    starts, in words (a long evaluation says what it does)."""
    stage = on_stage or (lambda _: None)
    stage(f"labelling test recordings {', '.join(map(str, test_ids))}")
    test_labelled = spec.labelled(test_ids, model.window.frame_rate_hz, junction=model.window.needs_roadmap)
    test = windows_of(test_labelled, model.window)
    notes = model_data_notes(model, spec.data_dir, [recording for recording, _ in test_labelled])
    del test_labelled  # the windows hold what is left to do: the recordings' rows go before the model runs
    stage(f"predicting {len(test):,} test windows")
    test_metrics, networks_metrics = _evaluations(model, test)
    result: dict[str, Any] = {"test": {**test_metrics, "recordings": list(map(int, test_ids)), "notes": notes}}
    if not len(test):
        return result
    if networks_metrics:
        result["baselines"] = networks_metrics
    baselines = None
    if folder is not None:
        try:
            baselines = FittedBaselines.load(folder)
        except BaselinesFileError as error:
            stage(f"{error} Fitting them again.")
    if baselines is None:
        baselines = _refit_baselines(model, spec, stage)
        if baselines is not None and folder is not None and _writable_model_folder(folder):
            baselines.save(folder)
    if baselines is not None:
        stage("scoring the baselines (majority, kinematic, trees) fitted on the model's training windows")
        try:
            result["baselines"] = {**baselines.metrics(test, model.window), **networks_metrics}
        except BaselinesFileError as error:
            stage(str(error))  # the baselines are context; the model's own metrics stand without them
    return result


def _refit_baselines(model: IntentModel, spec: DataSpec, stage: Callable[[str], None]) -> FittedBaselines | None:
    """The baselines fitted again on the model's training recordings, split and balanced as its
    training did; None when they cannot be found or give no window."""
    data = model.info.get("data", {})
    train_ids, train_dir = data.get("train_recordings"), data.get("data_dir")
    if not (train_ids and train_dir and Path(train_dir).is_dir()):
        return None
    try:
        stage(f"labelling training recordings {', '.join(map(str, train_ids))} for the baselines")
        train_spec = DataSpec(Path(train_dir), spec.roadmaps, spec.labels_csvs, spec.workspace, data.get("dataset"), spec.label_source)
        # The training procedure's own errors, split and balancing, so the baselines match train's.
        procedure = model.training or TrainConfig()
        train_labelled = train_spec.training_labelled(train_ids, model.window.frame_rate_hz, model.window.needs_roadmap, procedure)
        train = windows_of(train_labelled, model.window)
        if not len(train):
            return None
        train = train.subset(split_train_val(train, procedure.val_fraction, procedure.seed, procedure.split)[0])
        if procedure.balance:
            train = train.subset(undersample_majority(train.label, procedure.seed))
        stage(f"fitting the baselines (majority, kinematic, trees) on {len(train):,} training windows")
        return FittedBaselines.fit(train, model.window, procedure.seed)
    except IntentError:
        return None  # the baselines are context; the model's own metrics stand without them


def _writable_model_folder(folder: Path) -> bool:
    """Whether a refit may be kept in the model folder: never the shipped model's (read-only)."""
    from intent_core.workspace import is_shipped_model

    return not is_shipped_model(folder) and os.access(folder, os.W_OK)


def evaluate_saved(
    model_dir: Path, spec: DataSpec, test_ids: Sequence[int], write: bool = True, on_stage: Callable[[str], None] | None = None
) -> dict[str, Any]:
    """Metrics of a saved model on ``test_ids``; written into its metrics.json (test, baselines).

    Never into a shipped model's folder (``data/models/``, read-only): its metrics are the ones
    it was released with, and an evaluation on other data must not replace them.
    """
    from intent_core.model.checkpoint import read_metrics
    from intent_core.workspace import is_shipped_model

    model = IntentModel.load(model_dir)  # quick; a broken folder is then one sentence, before any progress line
    metrics = read_metrics(model_dir) or {}
    evaluated = evaluate_model(model, spec, test_ids, on_stage, folder=Path(model_dir))
    if "baselines" not in evaluated:
        metrics.pop("baselines", None)  # they were fitted for the old test: not to be shown beside the new one
    metrics.update(evaluated)
    if write and not is_shipped_model(model_dir):
        atomic_write_text(Path(model_dir) / METRICS_FILE, json.dumps(metrics, indent=2) + "\n")
    return metrics


def plot_history(history: list[dict[str, Any]], path: Path, title: str | None = None) -> None:
    """Training curves (loss and accuracy, train and validation) as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [record["epoch"] for record in history]
    figure, (loss_axis, accuracy_axis) = plt.subplots(1, 2, figsize=(9, 3.4))
    for key, label in (("train_loss", "train"), ("val_loss", "validation")):
        values = [record[key] for record in history]
        if any(v is not None for v in values):
            loss_axis.plot(epochs, [np.nan if v is None else v for v in values], label=label)
    for key, label in (("train_accuracy", "train"), ("val_accuracy", "validation")):
        values = [record[key] for record in history]
        if any(v is not None for v in values):
            accuracy_axis.plot(epochs, [np.nan if v is None else v for v in values], label=label)
    loss_axis.set(xlabel="epoch", ylabel="loss", title="loss")
    accuracy_axis.set(xlabel="epoch", ylabel="accuracy", title="accuracy", ylim=(0, 1.02))
    loss_axis.legend()
    accuracy_axis.legend()
    if title:
        figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=90)
    plt.close(figure)


def check_model_name(name: str, workspace: Workspace) -> Path:
    """The folder a new model called ``name`` goes to; IntentError for a bad or taken name."""
    if not re.fullmatch(MODEL_NAME_PATTERN, name or ""):
        raise IntentError(f"Model name {name!r} may only hold letters, digits, '-' and '_'.")
    check_output_name(name, "model folder")
    folder = workspace.model_dir(name)
    if folder.exists():
        raise IntentError(f"A model named {name!r} exists already in {workspace.models_dir}: choose another name.")
    return folder


def default_split(data_dir: Path | str, recording_ids: Sequence[int]) -> tuple[list[int], list[int]]:
    """Training and test recordings to offer first: the data folder's splits.json when it has a
    readable one (the bundled sample does), else every recording but the last, and the last."""
    ids = [int(r) for r in recording_ids]
    path = Path(data_dir) / SPLITS_FILE
    if path.is_file():
        try:
            splits = json.loads(path.read_text(encoding="utf-8"))
            train, test = [i for i in splits["train"] if i in ids], [i for i in splits["test"] if i in ids]
            if train and test:
                return train, test
        except (ValueError, KeyError, TypeError, UnicodeDecodeError):
            pass  # a broken splits.json only loses the suggestion
    return ids[:-1], ids[-1:]
