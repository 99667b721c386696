"""Runs: the label source (auto, the store, CSV files), the notes on what a model is applied to, and evaluating a saved model."""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from intent_core.cli import main
from intent_core.errors import IntentError
from intent_core.experiments import DataSpec, model_data_notes
from intent_core.experiments.runs import AUTOMATIC_LABELS, LABELS_AUTO, default_split, evaluate_saved, windows_of
from intent_core.model.checkpoint import IntentModel
from intent_core.model.fitted_baselines import BASELINES_FILE
from intent_core.model.settings import WindowConfig
from intent_core.store import LabelStore, reviewed_decision_counts
from intent_core.workspace import Workspace


def _corrected_store(workspace: Workspace, data_dir: Path) -> tuple[int, str, str]:
    """A store with the automatic labels of recording 7 and one correction; (track, automatic, corrected)."""
    labels = DataSpec(data_dir, workspace=workspace, label_source=LABELS_AUTO).labelled([7])[0][1]
    store = LabelStore(workspace.store_path)
    store.import_auto(labels)
    row = labels[(labels["excluded"] == "") & (labels["maneuver"].isin(["straight", "left", "right"]))].iloc[0]
    corrected = "left" if row["maneuver"] != "left" else "right"
    track = int(row["trackId"])
    store.decide(7, track, expected_version=store.get(7, track).version, annotator="ana", maneuver=corrected)
    return track, str(row["maneuver"]), corrected


def test_the_store_s_decisions_come_first_and_the_provenance_counts_them(small_dataset_dir: Path, tmp_path: Path) -> None:
    workspace = Workspace(tmp_path / "ws")
    track, automatic, corrected = _corrected_store(workspace, small_dataset_dir)
    assert reviewed_decision_counts(workspace.store_path) == {7: 1}

    spec = DataSpec(small_dataset_dir, workspace=workspace)  # the default: the store
    (_, labels), (_, other) = spec.labelled([7, 8])
    row = labels.set_index("trackId").loc[track]
    assert row["maneuver"] == corrected and row["status"] == "corrected" and row["annotator"] == "ana"
    assert (labels.drop(index=labels.index[labels["trackId"] == track])["status"] == "auto").all()
    assert (other["status"] == "auto").all(), "recording 8 has no decision: its automatic labels"
    record = spec.label_source_record()
    assert record == {
        "store": str(workspace.store_path), "decisions": 1, "by_recording": {"7": 1},
        "double_checked": {"tracks": 0, "rounds": {}}, "rest": AUTOMATIC_LABELS,
    }  # fmt: skip

    automatic_only = DataSpec(small_dataset_dir, workspace=workspace, label_source=LABELS_AUTO)
    assert automatic_only.labelled([7])[0][1].set_index("trackId").loc[track, "maneuver"] == automatic
    assert automatic_only.label_source_record() == AUTOMATIC_LABELS
    with pytest.raises(IntentError, match=r"^Unknown label source 'reviewed' \(expected one of store, auto, or labels CSV files\)\.$"):
        DataSpec(small_dataset_dir, workspace=workspace, label_source="reviewed")


def test_without_a_store_nothing_is_created_and_the_labels_are_automatic(small_dataset_dir: Path, tmp_path: Path) -> None:
    workspace = Workspace(tmp_path / "ws")
    spec = DataSpec(small_dataset_dir, workspace=workspace)
    spec.labelled([7])
    assert spec.label_source_record() == AUTOMATIC_LABELS and not workspace.store_path.exists()
    assert reviewed_decision_counts(workspace.store_path) == {}


def test_labels_store_or_auto_stands_alone_on_the_command_line(small_dataset_dir: Path, tmp_path: Path, capsys) -> None:
    status = main(
        ["evaluate", "--model", "data/models/intent-base", "--data", str(small_dataset_dir), "--test", "8", "--labels", "auto",
         "--labels", "x.csv", "--no-write"]
    )  # fmt: skip
    assert status == 1
    assert capsys.readouterr().err.strip() == (
        "error: --labels auto stands alone: give it once, or give labels CSV files instead (got auto x.csv)."
    )


def test_the_provenance_counts_the_tracks_two_annotators_decided_and_the_round_s_kappa(small_dataset_dir: Path, tmp_path: Path) -> None:
    from sklearn.metrics import cohen_kappa_score

    from intent_core.rounds import ReviewRounds, round_candidates

    workspace = Workspace(tmp_path / "ws")
    _corrected_store(workspace, small_dataset_dir)
    store = LabelStore(workspace.store_path)
    rounds = ReviewRounds(store)
    rounds.create("twice", round_candidates(store, {7: 25.0}), annotators=["ana", "bo"], double_share=1.0, created_by="ana", max_tracks=6)
    tracks = rounds.tracks("twice")
    ana, bo = [], []
    for index, (recording_id, track_id) in enumerate(zip(tracks["recording_id"], tracks["track_id"], strict=True)):
        for person, maneuver in (("ana", "left"), ("bo", "left" if index < 4 else "right")):
            rounds.decide("twice", int(recording_id), int(track_id), person, maneuver=maneuver)
        ana.append("left")
        bo.append("left" if index < 4 else "right")
    spec = DataSpec(small_dataset_dir, workspace=workspace)
    spec.labelled([7])
    checked = spec.label_source_record()["double_checked"]
    assert checked["tracks"] == 6
    # ana said left throughout: kappa is 0 however often bo agrees (scikit-learn says the same).
    assert checked["rounds"]["twice"] == pytest.approx(cohen_kappa_score(ana, bo)) == pytest.approx(0.0)


@dataclass
class _Recording:
    recording_id: int
    location_id: int
    warnings: list[str] = field(default_factory=list)


@dataclass
class _Model:
    info: dict[str, Any]
    window: WindowConfig = field(default_factory=WindowConfig)


def test_model_notes_name_training_recordings_unseen_locations_and_resampling(tmp_path: Path) -> None:
    data = {"frame_rate_hz": 25.0, "data_dir": str(tmp_path), "train_recordings": [1, 2], "locations": {"1": 101, "2": 101}}
    model = _Model({"data": data})
    recordings = [_Recording(2, 101), _Recording(5, 102, ["Recorded at 30 Hz, resampled to the model's 25 Hz.", "other"])]
    assert model_data_notes(model, tmp_path, recordings) == [  # type: ignore[arg-type]
        "Recording 02 was used to train this model: its scores are not a held-out test.",
        "Location 102 was never seen in training: expect lower accuracy than on a known junction.",
        "Recorded at 30 Hz, resampled to the model's 25 Hz.",
    ]
    # Another folder's recording 02 is another recording; a known location is no news.
    elsewhere = tmp_path / "other"
    assert model_data_notes(model, elsewhere, [_Recording(2, 101)]) == []  # type: ignore[arg-type]
    assert model_data_notes(_Model({"data": {**data, "locations": {}}}), elsewhere, [_Recording(2, 102)]) == []  # type: ignore[arg-type]
    # A model that reads the junction from the roadmap is made for new junctions: the note says what it hangs on.
    reads_roadmap = _Model({"data": data}, WindowConfig(feature_set="junction", encoding="junction"))
    assert model_data_notes(reads_roadmap, elsewhere, [_Recording(5, 102)]) == [  # type: ignore[arg-type]
        "Location 102 was never seen in training: this model reads the junction from the roadmap, so its arrows are only as good "
        "as the roads drawn there (every arm's entry and exit road)."
    ]


@pytest.fixture()
def tiny_model(tiny_model_dir: Path) -> Path:
    return tiny_model_dir


@pytest.mark.slow
def test_evaluate_scores_the_model_by_hand_and_refits_the_baselines_training_wrote(
    tiny_model: Path, small_dataset_dir: Path, tmp_path: Path
) -> None:
    model_dir = tmp_path / "model"
    shutil.copytree(tiny_model, model_dir)
    trained = json.loads((model_dir / "metrics.json").read_text())
    before = (model_dir / "metrics.json").read_bytes()
    spec = DataSpec(small_dataset_dir, workspace=tmp_path / "ws")

    metrics = evaluate_saved(model_dir, spec, [8], write=False)
    assert (model_dir / "metrics.json").read_bytes() == before, "write=False (--no-write) leaves metrics.json alone"
    model = IntentModel.load(model_dir)
    windows = windows_of(DataSpec(small_dataset_dir, workspace=tmp_path / "other").labelled([8]), model.window)
    predicted = model.predict_raw(windows.features).argmax(axis=1)
    assert metrics["test"]["accuracy"] == pytest.approx(float(np.mean(predicted == windows.label)), abs=1e-12)
    assert (metrics["test"]["n"], metrics["test"]["recordings"]) == (len(windows), [8])
    # The baselines training saved in the folder, scored on the new test windows.
    saved = metrics["baselines"]
    for name in ("majority", "kinematic", "trees"):
        assert saved[name]["accuracy"] == pytest.approx(trained["baselines"][name]["accuracy"], abs=1e-12), name
    # Without the file: the same training recordings, split and balance as training used give
    # the same baselines again, and the refit is kept in the folder for the next evaluation.
    (model_dir / BASELINES_FILE).unlink()
    refitted = evaluate_saved(model_dir, spec, [8], write=False)["baselines"]
    assert refitted == saved
    assert (model_dir / BASELINES_FILE).is_file()
    # A damaged file is said in one stage line and fitted again.
    (model_dir / BASELINES_FILE).write_bytes(b"\x00" * 64)
    stages: list[str] = []
    assert evaluate_saved(model_dir, spec, [8], write=False, on_stage=stages.append)["baselines"] == saved
    assert any(f"Baselines file {model_dir / BASELINES_FILE} cannot be read" in stage for stage in stages), stages

    written = evaluate_saved(model_dir, spec, [8])
    assert json.loads((model_dir / "metrics.json").read_text()) == json.loads(json.dumps(written))
    assert written["epochs_run"] == trained["epochs_run"], "the other keys of metrics.json are kept"


def test_evaluate_without_the_training_recordings_scores_the_saved_baselines_else_drops_them(
    tiny_model: Path, small_dataset_dir: Path, tmp_path: Path
) -> None:
    data = tmp_path / "only_08"
    data.mkdir()
    for path in small_dataset_dir.glob("08_*"):
        shutil.copy(path, data / path.name)
    shutil.copy(small_dataset_dir / "location_102.roadmap.json", data)
    model_dir = tmp_path / "model"
    shutil.copytree(tiny_model, model_dir)
    config = json.loads((model_dir / "config.json").read_text())
    config["data"]["data_dir"] = str(tmp_path / "moved_away")
    (model_dir / "config.json").write_text(json.dumps(config))
    spec = DataSpec(data, workspace=tmp_path / "ws")
    # The baselines saved at training need none of the training recordings.
    kept = evaluate_saved(model_dir, spec, [8], write=False)
    assert {"majority", "kinematic", "trees"} <= set(kept["baselines"])
    (model_dir / BASELINES_FILE).unlink()
    metrics = evaluate_saved(model_dir, spec, [8])
    assert metrics["test"]["n"] > 0 and metrics["test"]["recordings"] == [8]
    assert metrics["test"] == kept["test"]
    assert "baselines" not in metrics, "no stale baselines (fitted for another test) beside the new test metrics"
    assert "baselines" not in json.loads((model_dir / "metrics.json").read_text())


def test_the_offered_split_is_the_folders_splits_json_else_all_but_the_last(tmp_path: Path) -> None:
    assert default_split(tmp_path, [3, 1, 2]) == ([3, 1], [2])
    (tmp_path / "splits.json").write_text(json.dumps({"train": [1, 2, 9], "test": [3, 8]}))
    assert default_split(tmp_path, [1, 2, 3]) == ([1, 2], [3]), "ids the folder lacks are dropped"
    assert default_split(tmp_path, [1, 2]) == ([1], [2]), "no test id left: the plain rule"
    (tmp_path / "splits.json").write_text("{not json")
    assert default_split(tmp_path, [1, 2, 3]) == ([1, 2], [3])


def test_evaluate_never_writes_into_a_shipped_model(
    tiny_model: Path, small_dataset_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    shipped = tmp_path / "models"
    model_dir = shipped / "released"
    shutil.copytree(tiny_model, model_dir)
    monkeypatch.setattr("intent_core.workspace.SHIPPED_MODELS_DIR", shipped)
    released = (model_dir / "metrics.json").read_bytes()
    (model_dir / BASELINES_FILE).unlink()  # a refit is not kept in a shipped folder either

    code = main(
        ["evaluate", "--model", str(model_dir), "--data", str(small_dataset_dir), "--test", "7", "--workspace", str(tmp_path / "ws")]
    )
    assert code == 0
    assert (model_dir / "metrics.json").read_bytes() == released, "the released metrics stand"
    assert not (model_dir / BASELINES_FILE).exists()
    assert "is a shipped model (read-only)" in capsys.readouterr().out


def test_labelled_recordings_come_back_from_the_workspaces_label_cache_until_the_roadmap_changes(
    small_dataset_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """#31: evaluate and training read the labels the app (or an earlier run) cached, by recording
    and roadmap content, instead of labelling every recording again."""
    import pandas as pd

    from intent_core.labelling import cache as labels_cache
    from intent_core.labelling.pipeline import label_recording
    from intent_core.roadmap import Roadmap

    workspace = Workspace(tmp_path / "ws")
    first = DataSpec(small_dataset_dir, workspace=workspace, label_source=LABELS_AUTO).labelled([7, 8])
    calls: list[int] = []

    def counting(recording, roadmap):  # type: ignore[no-untyped-def]
        calls.append(recording.recording_id)
        return label_recording(recording, roadmap)

    monkeypatch.setattr(labels_cache, "label_recording", counting)
    again = DataSpec(small_dataset_dir, workspace=workspace, label_source=LABELS_AUTO).labelled([7, 8])
    assert calls == [], "both recordings' labels were read back"
    for (_, before), (_, after) in zip(first, again, strict=True):
        pd.testing.assert_frame_equal(before, after)
    # The pipeline's own labels, computed apart from the cache, are what came back.
    roadmap_path = next(small_dataset_dir.glob("location_101.roadmap.json"))
    pd.testing.assert_frame_equal(label_recording(first[0][0], Roadmap.load(roadmap_path)).labels, again[0][1])

    # Other roadmap bytes for location 101 are another entry: recording 7 is labelled anew.
    edited = tmp_path / "location_101.roadmap.json"
    edited.write_text(roadmap_path.read_text() + "\n")
    DataSpec(small_dataset_dir, workspace=workspace, label_source=LABELS_AUTO, roadmaps=[edited]).labelled([7])
    assert calls == [7]


@pytest.mark.slow
def test_a_distilled_run_trains_on_targets_cross_fitted_over_its_training_locations(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`--distill`: each member's training windows get targets from trees fitted on the other
    training locations (model/distill.py); without it, the plain labels."""
    from intent_core.experiments import runs
    from intent_core.model.presets import PRESETS
    from intent_core.workspace import SAMPLE_DATA_DIR

    seen: list[tuple[np.ndarray, np.ndarray | None]] = []

    class Captured(Exception):
        """Raised once the training's inputs are seen: the training itself is not under test here."""

    def recording(train, val, model_config, training, **kwargs):  # type: ignore[no-untyped-def]
        seen.append((train.label.copy(), kwargs.get("targets")))
        raise Captured

    monkeypatch.setattr(runs, "train_model", recording)
    spec = DataSpec(SAMPLE_DATA_DIR, workspace=tmp_path / "ws", label_source=LABELS_AUTO)
    base = PRESETS["transfer"].settings.with_values({"epochs": 1, "ensemble": 1, "patience": 0})
    for settings in (base.with_values({"distill": 0.4}), base):
        with pytest.raises(Captured):
            runs.train_and_evaluate(spec, [1, 2, 4, 5], [3], settings)
    (labels, targets), (_, plain) = seen
    assert plain is None
    assert targets is not None and targets.shape == (len(labels), 3)
    np.testing.assert_allclose(targets.sum(axis=1), 1.0, atol=1e-5)
    assert (targets[np.arange(len(labels)), labels] >= 0.6 - 1e-6).all(), "the true maneuver keeps 1 - 0.4"
    assert (targets.max(axis=1) < 1.0 - 1e-6).mean() > 0.5, "most windows get some of the trees' doubt"


def test_a_model_with_trees_is_its_networks_and_its_trees_baseline_blended(tmp_path: Path) -> None:
    """#28 (``trees_weight``): the model's trees are the trees baseline on its inputs (the same fit),
    its test score is the blend of its networks' mean and those trees, and the networks alone are
    a baselines entry beside them; evaluate scores the saved folder the same."""
    from dataclasses import replace

    from intent_core.experiments import runs
    from intent_core.model.fitted_baselines import NETWORKS_ALONE, TREES_ON_INPUTS, FittedBaselines
    from intent_core.model.presets import PRESETS
    from intent_core.workspace import SAMPLE_DATA_DIR

    spec = DataSpec(SAMPLE_DATA_DIR, workspace=tmp_path / "ws", label_source=LABELS_AUTO)
    settings = PRESETS["transfer"].settings.with_values({"epochs": 1, "ensemble": 2, "patience": 0, "trees_weight": 0.4})
    metrics = runs.train_and_evaluate(spec, [1, 2, 4, 5], [3], settings, out_dir=tmp_path / "m").metrics
    model = IntentModel.load(tmp_path / "m")
    assert model.trees_weight == pytest.approx(0.4) and len(model.members) == 1
    saved_trees = FittedBaselines.load(tmp_path / "m").trees_on_inputs  # type: ignore[union-attr]
    assert saved_trees is not None and model.trees is not None
    np.testing.assert_array_equal(model.trees.arrays.threshold, saved_trees.arrays.threshold)  # type: ignore[union-attr]

    test = windows_of(
        DataSpec(SAMPLE_DATA_DIR, workspace=tmp_path / "other", label_source=LABELS_AUTO).labelled([3], junction=True), model.window
    )
    networks = replace(model, trees=None).predict_raw(test.features)
    trees = saved_trees.predict_proba(test.encoded(model.window).features)
    blended = (0.6 * networks + 0.4 * trees).argmax(axis=1)
    assert metrics["test"]["accuracy"] == pytest.approx(float(np.mean(blended == test.label)), abs=1e-12)
    alone = metrics["baselines"][NETWORKS_ALONE]
    assert alone["accuracy"] == pytest.approx(float(np.mean(networks.argmax(axis=1) == test.label)), abs=1e-12)
    assert metrics["baselines"][TREES_ON_INPUTS]["accuracy"] == pytest.approx(float(np.mean(trees.argmax(axis=1) == test.label)), abs=1e-12)
    assert (blended != networks.argmax(axis=1)).any(), "the trees change some predictions, so the blend is seen"

    evaluated = evaluate_saved(tmp_path / "m", spec, [3], write=False)
    assert evaluated["test"]["accuracy"] == pytest.approx(metrics["test"]["accuracy"], abs=1e-12)
    assert evaluated["baselines"][NETWORKS_ALONE]["accuracy"] == pytest.approx(alone["accuracy"], abs=1e-12)
