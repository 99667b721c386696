"""A trained intention model on disk: its folder's files, loading and saving, and their errors.

A model folder holds config.json (window, architecture, normalisation, training, provenance),
weights.safetensors (no code is executed on load), and optionally metrics.json, history.json,
an ensemble's further members under ``members/<k>`` and, for a model whose training gives trees a
weight (``trees_weight``), its trees as ``trees.safetensors`` (node arrays, no pickle).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Final

import numpy as np
import torch

from intent_core.errors import IntentError
from intent_core.model.features import MANEUVER_CLASSES
from intent_core.model.fitted_baselines import TREES_FILE, BaselinesFileError, FittedTrees
from intent_core.model.network import EXIT_ABSENT_AT_MOST, EXIT_MASK_LOGIT, IntentLSTM, ModelConfig, predict_proba
from intent_core.model.settings import MAX_ENSEMBLE, TrainConfig, WindowConfig
from intent_core.model.windows import Standardiser
from intent_core.workspace import MODEL_CONFIG_FILE, MODEL_WEIGHTS_FILE

MODEL_FORMAT: Final[str] = "intent-model/1"
WEIGHTS_FILE: Final[str] = MODEL_WEIGHTS_FILE
CONFIG_FILE: Final[str] = MODEL_CONFIG_FILE  # spelled once, in the torch-free workspace module
METRICS_FILE: Final[str] = "metrics.json"
HISTORY_FILE: Final[str] = "history.json"
CURVES_FILE: Final[str] = "curves.png"
MEMBERS_DIR: Final[str] = "members"
PREDICT_CHUNK_WINDOWS: Final[int] = 1024
"""Windows :meth:`IntentModel.predict_raw` prepares and runs at once, as many as a network's own
batch (network.PREDICT_BATCH). 40-frame windows of 11 inputs: about 2 MB of inputs, 4 MB on the
way through the quantiles. At 8,192 the copies made on the way put `evaluate` of the sample's
test recordings 24 MB higher (411-414 MB peak against 387-390 MB after its predictions)."""
PREDICT_CHUNK_BYTES: Final[int] = 4 * 1024 * 1024
"""A chunk's network inputs (float32) at most, which caps PREDICT_CHUNK_WINDOWS for a wide input:
the transfer preset's 11 inputs with 8 bins each are 99, and 1,024 windows of them put `evaluate`
at 391-395 MB against 369-370 MB for 256 windows a chunk."""
MAX_JSON_BYTES: Final[int] = 4 * 1024 * 1024
"""The largest config, metrics or history file read (the shipped model's are 3-15 KB)."""


class ModelFileError(IntentError, ValueError):
    """A model folder or checkpoint is missing, corrupt or does not match its config."""


def save_weights(model: IntentLSTM, path: Path) -> None:
    """Write the network's weights as a safetensors file."""
    from safetensors.torch import save_file

    save_file({name: tensor.detach().cpu().contiguous() for name, tensor in model.state_dict().items()}, str(path))


def load_weights(model: IntentLSTM, path: Path) -> None:
    """Load safetensors weights into ``model``; a clear ModelFileError on any mismatch."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    if not path.is_file():
        raise ModelFileError(f"Model weights {path} are missing (expected {WEIGHTS_FILE} beside {CONFIG_FILE}).")
    try:
        state = load_file(str(path))
    except (SafetensorError, OSError, ValueError) as error:
        raise ModelFileError(f"Model weights {path} are corrupt or not a safetensors file ({error}).") from None
    expected = model.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    if missing or unexpected:
        raise ModelFileError(
            f"Model weights {path} do not match {CONFIG_FILE}: missing {missing[:3] or 'none'}, unexpected {unexpected[:3] or 'none'}."
        )
    for name, tensor in state.items():
        if tuple(tensor.shape) != tuple(expected[name].shape):
            raise ModelFileError(
                f"Model weights {path} do not match {CONFIG_FILE}: {name} has shape {tuple(tensor.shape)}, expected {tuple(expected[name].shape)}."
            )
    broken = [name for name, tensor in state.items() if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all())]
    if broken:
        raise ModelFileError(f"Model weights {path} are broken: {broken[0]} holds NaN or infinite values (retrain the model).")
    model.load_state_dict(state)


def read_json(path: Path, what: str) -> dict[str, Any]:
    """A JSON object from ``path``; ModelFileError naming ``what`` when it is missing or broken."""
    if not path.is_file():
        raise ModelFileError(f"{what} {path} is missing.")
    size = path.stat().st_size
    if size > MAX_JSON_BYTES:
        raise ModelFileError(
            f"{what} {path} is {size / 2**20:.0f} MB: at most {MAX_JSON_BYTES // 2**20} MB is read (a model's are a few KB)."
        )
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ModelFileError(f"{what} {path} is not valid JSON ({error}).") from None
    if not isinstance(data, dict):
        raise ModelFileError(f"{what} {path} must hold a JSON object.")
    return data


@dataclass
class IntentModel:
    """A trained model: network, window settings, standardiser, training settings and provenance."""

    network: IntentLSTM
    window: WindowConfig
    standardiser: Standardiser
    training: TrainConfig | None = None
    info: dict[str, Any] = field(default_factory=dict)
    members: list[IntentModel] = field(default_factory=list)
    """Further models of a seed ensemble: their probabilities are averaged with this one's. Each
    keeps its own standardiser (it was trained on its own split of the training tracks)."""
    trees: FittedTrees | None = None
    """Gradient-boosted trees fitted on the model's own inputs (the first member's training split),
    which give ``training.trees_weight`` of its probabilities. At a junction it never saw, trees
    read the cues of the last moments before a turn (braking, the lane's side) better than the
    networks, and the networks read the approach better (the README's #28 section)."""

    @property
    def trees_weight(self) -> float:
        """The share of the probabilities the trees give (0 for a model without trees)."""
        return self.training.trees_weight if self.training is not None and self.trees is not None else 0.0

    @property
    def architecture(self) -> ModelConfig:
        """The network's config (architecture and input size)."""
        return self.network.config

    @property
    def chunk_windows(self) -> int:
        """Windows prepared and run at once: PREDICT_CHUNK_WINDOWS, fewer where their inputs would
        pass PREDICT_CHUNK_BYTES."""
        per_window = 4 * self.window.window_frames * self.architecture.input_size
        return max(1, min(PREDICT_CHUNK_WINDOWS, PREDICT_CHUNK_BYTES // per_window))

    def prepare(self, features: np.ndarray) -> np.ndarray:
        """Network inputs of raw windows (N, W, F) in dataset units: encoded, then standardised."""
        return self.standardiser.transform(self.window.encode(features))

    def predict_raw(self, features: np.ndarray) -> np.ndarray:
        """Probabilities (N, classes) of raw windows (N, W, F) in dataset units: the networks'
        mean, blended with the trees' probabilities where the model has trees."""
        return self.blend(*self.predict_parts(features))

    def blend(self, networks: np.ndarray, trees: np.ndarray | None) -> np.ndarray:
        """The model's probabilities from its networks' mean and its trees' (None: no trees)."""
        if trees is None:
            return networks
        return (1.0 - self.trees_weight) * networks + self.trees_weight * trees

    def predict_parts(self, features: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The networks' mean probabilities (N, classes) of raw windows (N, W, F) in dataset units,
        and the trees' (None without trees), :attr:`chunk_windows` at a time: each window's inputs
        are its own, and a whole recording's encoded and standardised copies (float64 on the way)
        would cost gigabytes at 4M rows."""
        chunk = self.chunk_windows
        if len(features) > chunk:
            parts = [self.predict_parts(features[start : start + chunk]) for start in range(0, len(features), chunk)]
            networks = np.concatenate([part[0] for part in parts])
            return networks, None if self.trees_weight == 0 else np.concatenate([part[1] for part in parts])
        # The members share the window (checked on load), so the encoding is built once for all of
        # them; each standardises it with its own statistics. The members then run one after another:
        # their weights stacked into one batched product were slower on the CPU (3 tanh LSTMs of 32
        # units on 144 windows: 5.7 ms one after another, 9.7 ms as one bmm loop, 6.8 ms as one
        # block-diagonal LSTM of 96 units, 2 threads).
        encoded = self.window.encode(features)
        probabilities = predict_proba(self.network, self.standardiser.transform(encoded))
        for member in self.members:
            probabilities = probabilities + predict_proba(member.network, member.standardiser.transform(encoded))
        networks = probabilities / (1 + len(self.members))
        if self.trees is None or self.trees_weight == 0:
            return networks, None
        trees = self.trees.predict_proba(encoded)
        if self.architecture.mask_inputs:
            # The trees know nothing of the exits: the networks' exit mask applies to theirs too.
            absent = encoded[:, -1, list(self.architecture.mask_inputs)] <= EXIT_ABSENT_AT_MOST
            trees = trees * np.exp(-EXIT_MASK_LOGIT * absent)
            trees /= trees.sum(axis=1, keepdims=True)
        return networks, trees

    def config_dict(self) -> dict[str, Any]:
        """The config.json content (without the save time)."""
        return {
            "format": MODEL_FORMAT,
            "classes": list(MANEUVER_CLASSES),
            "features": list(self.window.columns),
            "inputs": list(self.window.input_names),
            "window": self.window.to_dict(),
            "architecture": self.architecture.to_dict(),
            "normalisation": self.standardiser.to_dict(),
            # The weight the trees have in what this model predicts (none without trees).
            "training": replace(self.training, trees_weight=self.trees_weight).to_dict() if self.training else None,
            **self.info,
        }

    def save(self, folder: Path | str, metrics: dict[str, Any] | None = None, history: list[dict[str, Any]] | None = None) -> Path:
        """Write the model folder (weights, config, optional metrics and history, ensemble members)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        save_weights(self.network, folder / WEIGHTS_FILE)
        info = {**self.config_dict(), "saved": datetime.now(UTC).isoformat(timespec="seconds")}
        if self.members:
            # The folder stays a valid single model (this member) for any reader of the contract.
            info["ensemble_members"] = [f"{MEMBERS_DIR}/{index}" for index in range(1, len(self.members) + 1)]
        (folder / CONFIG_FILE).write_text(json.dumps(info, indent=2) + "\n")
        if metrics is not None:
            (folder / METRICS_FILE).write_text(json.dumps(metrics, indent=2) + "\n")
        if history is not None:
            (folder / HISTORY_FILE).write_text(json.dumps(history, indent=2) + "\n")
        for index, member in enumerate(self.members, start=1):
            member.save(folder / MEMBERS_DIR / str(index))
        if self.trees is not None:
            self.trees.save(folder / TREES_FILE)
        return folder

    @classmethod
    def load(cls, folder: Path | str, *, _nested: bool = False) -> IntentModel:
        """Load a model folder; every problem is one ModelFileError sentence. Members of an
        ensemble (``_nested``) may not list members of their own."""
        folder = Path(folder)
        if not folder.is_dir():
            raise ModelFileError(f"Model folder {folder} does not exist (expected {CONFIG_FILE} and {WEIGHTS_FILE} in it).")
        config = read_json(folder / CONFIG_FILE, "Model config")
        if config.get("format") != MODEL_FORMAT:
            raise ModelFileError(f"Model config {folder / CONFIG_FILE} has format {config.get('format')!r} (expected {MODEL_FORMAT!r}).")
        if tuple(config.get("classes", ())) != MANEUVER_CLASSES:
            raise ModelFileError(
                f"Model config {folder / CONFIG_FILE} has classes {config.get('classes')} (expected {list(MANEUVER_CLASSES)})."
            )
        try:
            window = WindowConfig.from_dict(config["window"])
            architecture = ModelConfig.from_dict(config["architecture"])
            standardiser = Standardiser.from_dict(config["normalisation"])
            training = TrainConfig.from_dict(config["training"]) if config.get("training") else None
        except (KeyError, TypeError, ValueError, OverflowError) as error:
            raise ModelFileError(
                f"Model config {folder / CONFIG_FILE} is incomplete or invalid ({type(error).__name__}: {error})."
            ) from None
        if architecture.num_classes != len(MANEUVER_CLASSES):
            raise ModelFileError(
                f"Model config {folder / CONFIG_FILE} has {architecture.num_classes} output classes (expected {len(MANEUVER_CLASSES)})."
            )
        if (
            len(standardiser.mean) != architecture.features
            or len(window.input_names) != architecture.features
            or standardiser.bins != architecture.input_bins
        ):
            raise ModelFileError(
                f"Model config {folder / CONFIG_FILE} is inconsistent: {len(window.input_names)} inputs, "
                f"{len(standardiser.mean)} normalisation values with {standardiser.bins} bins each, input size "
                f"{architecture.input_size} with {architecture.input_bins} bins."
            )
        if "features" in config and list(config["features"]) != list(window.columns):
            raise ModelFileError(
                f"Model config {folder / CONFIG_FILE} lists features {config['features']}, but feature set {window.feature_set} "
                f"is {list(window.columns)}."
            )
        network = IntentLSTM(architecture, initialise=False)  # load_weights sets every weight (strict)
        load_weights(network, folder / WEIGHTS_FILE)
        network.eval()
        with torch.inference_mode():
            probe = torch.softmax(network(torch.zeros(2, window.window_frames, architecture.input_size)), dim=1)
        if not bool(torch.isfinite(probe).all()):
            raise ModelFileError(f"Model {folder} is broken: its outputs are NaN for a plain input (retrain the model).")
        known = {
            "format",
            "classes",
            "features",
            "inputs",
            "window",
            "architecture",
            "normalisation",
            "training",
            "saved",
            "ensemble_members",
        }
        members = []
        listed = config.get("ensemble_members", [])
        if not isinstance(listed, list) or len(listed) > MAX_ENSEMBLE:
            raise ModelFileError(f"Model config {folder / CONFIG_FILE}: ensemble_members must be a list of at most {MAX_ENSEMBLE} folders.")
        if _nested and listed:
            raise ModelFileError(f"Model {folder}: an ensemble member lists members of its own ({listed!r}): members are plain models.")
        for relative in listed:
            member = cls.load(_member_folder(folder, relative), _nested=True)
            if member.window != window:
                raise ModelFileError(f"Model {folder}: ensemble member {relative!r} has another window than the model.")
            members.append(member)
        return cls(
            network=network,
            window=window,
            standardiser=standardiser,
            training=training,
            info={k: v for k, v in config.items() if k not in known},
            members=members,
            trees=None if _nested or training is None or training.trees_weight == 0 else _load_trees(folder, window, training),
        )


def _load_trees(folder: Path, window: WindowConfig, training: TrainConfig) -> FittedTrees:
    """The trees a model's training gives a weight, read from its folder and checked against its inputs."""
    path = folder / TREES_FILE
    if not path.is_file():
        raise ModelFileError(
            f"Model {folder} gives trees {training.trees_weight:g} of its probabilities, but {path} is missing "
            "(expected the trees saved by train beside its weights)."
        )
    try:
        trees = FittedTrees.load(path)
    except BaselinesFileError as error:
        raise ModelFileError(str(error)) from None
    if trees.columns != window.input_names:
        raise ModelFileError(
            f"Trees file {path} reads inputs {', '.join(trees.columns)}; the model's window has {', '.join(window.input_names)}."
        )
    return trees


def with_trees(model: IntentModel, trees: FittedTrees | None, trees_weight: float) -> IntentModel:
    """``model`` (a plain network, an ensemble's member) with ``trees`` given ``trees_weight`` of its probabilities."""
    if model.training is None:
        raise ValueError("a model without its training settings cannot record a trees weight")
    return replace(model, trees=trees, training=replace(model.training, trees_weight=trees_weight))


def _member_folder(folder: Path, relative: object) -> Path:
    """The folder of an ensemble member listed as ``relative``: a folder right inside the model's
    ``members/``, after resolving links and ``..`` (never the model itself or another folder)."""
    members = (folder / MEMBERS_DIR).resolve()
    target = (folder / str(relative)).resolve() if isinstance(relative, str) else None
    if target is None or target.parent != members or not target.is_dir():
        raise ModelFileError(
            f"Model {folder}: ensemble member {relative!r} is not a folder inside {folder / MEMBERS_DIR} (expected '{MEMBERS_DIR}/<k>')."
        )
    return target


def read_metrics(folder: Path | str) -> dict[str, Any] | None:
    """A model folder's metrics.json, or None when it has none."""
    path = Path(folder) / METRICS_FILE
    return read_json(path, "Metrics") if path.is_file() else None


def epochs_trained(folder: Path | str, metrics: dict[str, Any] | None = None) -> int | None:
    """How many epochs a model folder's training ran: metrics.json's ``epochs_run``, else the
    length of its history.json (a model assembled from members has only that), else None."""
    recorded = (metrics if metrics is not None else read_metrics(folder) or {}).get("epochs_run")
    if recorded is not None:
        return int(recorded)
    try:
        history = json.loads((Path(folder) / HISTORY_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None  # no history, or a broken one: the count is a detail of a listing, not worth a failure
    return len(history) if isinstance(history, list) else None
