"""A trained intention model as one object: network, window settings, standardiser; its folder on
disk; and the inference API the app uses (per-frame probabilities, per-track timelines)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Final

import numpy as np
import pandas as pd
import torch

from intent_core.constants import EXCLUDED_NONE
from intent_core.data.recording import Recording, track_runs
from intent_core.data.resample import resample_recording, resampled_note
from intent_core.features import CLASS_NAMES
from intent_core.labelling.vfa import exclusion_reasons
from intent_core.model import (
    CONFIG_FILE,
    HISTORY_FILE,
    METRICS_FILE,
    MODEL_FORMAT,
    WEIGHTS_FILE,
    IntentLSTM,
    ModelConfig,
    ModelFileError,
    load_weights,
    read_json,
    save_weights,
)
from intent_core.training import TrainConfig, predict_proba
from intent_core.windows import Standardiser, WindowConfig, window_row_index

PROBABILITY_COLUMNS: Final[tuple[str, ...]] = tuple(f"p_{name}" for name in CLASS_NAMES)
MEMBERS_DIR: Final[str] = "members"
MAX_ENSEMBLE_MEMBERS: Final[int] = 8


@dataclass
class IntentModel:
    network: IntentLSTM
    window: WindowConfig
    standardiser: Standardiser
    training: TrainConfig | None = None
    info: dict[str, Any] = field(default_factory=dict)
    members: list[IntentModel] = field(default_factory=list)
    """Further models of a seed ensemble: their probabilities are averaged with this one's. Each
    keeps its own standardiser (it was trained on its own split of the training tracks)."""

    @property
    def architecture(self) -> ModelConfig:
        return self.network.config

    def prepare(self, features: np.ndarray) -> np.ndarray:
        """Network inputs of raw windows (N, W, F) in dataset units: encoded, then standardised."""
        return self.standardiser.transform(self.window.encode(features))

    def predict_raw(self, features: np.ndarray) -> np.ndarray:
        """Probabilities (N, classes) of raw windows (N, W, F) in dataset units (an ensemble's mean)."""
        probabilities = predict_proba(self.network, self.prepare(features))
        for member in self.members:
            probabilities = probabilities + member.predict_raw(features)
        return probabilities / (1 + len(self.members))

    def config_dict(self) -> dict[str, Any]:
        return {
            "format": MODEL_FORMAT,
            "classes": list(CLASS_NAMES),
            "features": list(self.window.columns),
            "inputs": list(self.window.input_names),
            "window": self.window.to_dict(),
            "architecture": self.architecture.to_dict(),
            "normalisation": self.standardiser.to_dict(),
            "training": self.training.to_dict() if self.training else None,
            **self.info,
        }

    def save(self, folder: Path | str, metrics: dict[str, Any] | None = None, history: list[dict[str, Any]] | None = None) -> Path:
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
        return folder

    @classmethod
    def load(cls, folder: Path | str) -> IntentModel:
        """Load a model folder; every problem is one ModelFileError sentence."""
        folder = Path(folder)
        if not folder.is_dir():
            raise ModelFileError(f"Model folder {folder} does not exist (expected {CONFIG_FILE} and {WEIGHTS_FILE} in it).")
        config = read_json(folder / CONFIG_FILE, "Model config")
        if config.get("format") != MODEL_FORMAT:
            raise ModelFileError(f"Model config {folder / CONFIG_FILE} has format {config.get('format')!r} (expected {MODEL_FORMAT!r}).")
        if tuple(config.get("classes", ())) != CLASS_NAMES:
            raise ModelFileError(f"Model config {folder / CONFIG_FILE} has classes {config.get('classes')} (expected {list(CLASS_NAMES)}).")
        try:
            window = WindowConfig.from_dict(config["window"])
            architecture = ModelConfig.from_dict(config["architecture"])
            standardiser = Standardiser.from_dict(config["normalisation"])
            training = TrainConfig.from_dict(config["training"]) if config.get("training") else None
        except (KeyError, TypeError, ValueError, OverflowError) as error:
            raise ModelFileError(
                f"Model config {folder / CONFIG_FILE} is incomplete or invalid ({type(error).__name__}: {error})."
            ) from None
        if len(standardiser.mean) != architecture.input_size or len(window.input_names) != architecture.input_size:
            raise ModelFileError(
                f"Model config {folder / CONFIG_FILE} is inconsistent: {len(window.input_names)} inputs, "
                f"{len(standardiser.mean)} normalisation values, input size {architecture.input_size}."
            )
        if "features" in config and list(config["features"]) != list(window.columns):
            raise ModelFileError(
                f"Model config {folder / CONFIG_FILE} lists features {config['features']}, but feature set {window.feature_set} "
                f"is {list(window.columns)}."
            )
        network = IntentLSTM(architecture)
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
        for relative in config.get("ensemble_members", [])[:MAX_ENSEMBLE_MEMBERS]:
            member = cls.load(folder / str(relative)) if str(relative).startswith(f"{MEMBERS_DIR}/") else None
            if member is None or member.window != window:
                raise ModelFileError(f"Model {folder}: ensemble member {relative!r} is missing or has another window than the model.")
            members.append(member)
        return cls(
            network=network,
            window=window,
            standardiser=standardiser,
            training=training,
            info={k: v for k, v in config.items() if k not in known},
            members=members,
        )

    def predictor(self, recording: Recording, excluded: pd.Series | None = None) -> RecordingPredictor:
        return RecordingPredictor(self, recording, excluded)


def read_metrics(folder: Path | str) -> dict[str, Any] | None:
    path = Path(folder) / METRICS_FILE
    return read_json(path, "Metrics") if path.is_file() else None


class RecordingPredictor:
    """Batched predictions over one recording, at the recording's own frames.

    A recording at another frame rate than the model's is resampled to the model's rate inside
    (``notes`` says so); frames asked for and returned are always the recording's own.
    """

    def __init__(self, model: IntentModel, recording: Recording, excluded: pd.Series | None = None) -> None:
        self.model = model
        self.source_recording = recording
        self.source_hz = recording.meta.frame_rate_hz
        self.model_hz = model.window.frame_rate_hz
        reasons = exclusion_reasons(recording.tracks, recording.tracks_meta) if excluded is None else excluded
        self.recording = resample_recording(recording, self.model_hz)
        self.notes = [resampled_note(self.source_hz, self.model_hz)] if self.source_hz != self.model_hz else []
        tracks = self.recording.tracks
        self.values = tracks[list(model.window.columns)].to_numpy(dtype=np.float32)
        track_ids = tracks["trackId"].to_numpy()
        frames = tracks["frame"].to_numpy()
        starts, ends = track_runs(track_ids)
        eligible = reasons.reindex(track_ids[starts]).fillna(EXCLUDED_NONE).to_numpy() == EXCLUDED_NONE
        self.track_ids = track_ids[starts][eligible]
        self.start_rows = starts[eligible]
        self.first_frames = frames[starts][eligible]  # at the model's rate
        self.last_frames = frames[ends][eligible]
        if self.recording is recording:
            self.source_first, self.source_last = self.first_frames, self.last_frames
        else:  # each track's span in the recording's own frames, from its rows
            spans = recording.tracks.groupby("trackId")["frame"].agg(["min", "max"]).reindex(self.track_ids)
            self.source_first, self.source_last = spans["min"].to_numpy(), spans["max"].to_numpy()

    def _model_frames(self, positions: np.ndarray, source_frames: np.ndarray) -> np.ndarray:
        """Window end frames at the model's rate for recording frames, kept inside each track."""
        if self.source_hz == self.model_hz:
            return source_frames
        mapped = np.rint(source_frames * (self.model_hz / self.source_hz)).astype(np.int64)
        return np.clip(mapped, self.first_frames[positions], self.last_frames[positions])

    def _probabilities(self, positions: np.ndarray, source_frames: np.ndarray) -> np.ndarray:
        end_frames = self._model_frames(positions, source_frames)
        rows, _ = window_row_index(self.start_rows[positions], self.first_frames[positions], end_frames, self.model.window.window_frames)
        with torch.inference_mode():
            return self.model.predict_raw(self.values[rows])

    def visible_at(self, frame: int) -> np.ndarray:
        """Positions (into the eligible tracks) of the vehicles present at recording ``frame``."""
        return np.flatnonzero((self.source_first <= frame) & (self.source_last >= frame))

    def frame_probabilities(self, frame: int) -> pd.DataFrame:
        """trackId and p_straight/p_left/p_right of every eligible vehicle visible at ``frame``,
        each from its last W frames (edge-padded when it has fewer)."""
        positions = self.visible_at(frame)
        probabilities = (
            self._probabilities(positions, np.full(len(positions), frame)) if len(positions) else np.zeros((0, len(CLASS_NAMES)))
        )
        result = pd.DataFrame(probabilities, columns=list(PROBABILITY_COLUMNS))
        result.insert(0, "trackId", self.track_ids[positions])
        return result

    def frames_probabilities(self, frames: np.ndarray) -> pd.DataFrame:
        """frame, trackId and probabilities for every eligible vehicle visible at each of ``frames``,
        in one batch (playback predicts a block of frames at once)."""
        frames = np.asarray(frames, dtype=np.int64)
        visible = (self.source_first[None, :] <= frames[:, None]) & (self.source_last[None, :] >= frames[:, None])
        frame_index, positions = np.nonzero(visible)
        end_frames = frames[frame_index]
        probabilities = self._probabilities(positions, end_frames) if len(positions) else np.zeros((0, len(CLASS_NAMES)))
        result = pd.DataFrame(probabilities, columns=list(PROBABILITY_COLUMNS))
        result.insert(0, "trackId", self.track_ids[positions])
        result.insert(0, "frame", end_frames)
        return result

    def track_timeline(self, track_id: int, stride_frames: int = 5) -> pd.DataFrame:
        """Probabilities over a track's life every ``stride_frames`` recording frames (and at its last frame)."""
        matches = np.flatnonzero(self.track_ids == track_id)
        if len(matches) == 0:
            return pd.DataFrame(columns=["frame", *PROBABILITY_COLUMNS])
        position = int(matches[0])
        frames = np.arange(self.source_first[position], self.source_last[position] + 1, stride_frames)
        if frames[-1] != self.source_last[position]:
            frames = np.append(frames, self.source_last[position])
        probabilities = self._probabilities(np.full(len(frames), position), frames)
        result = pd.DataFrame(probabilities, columns=list(PROBABILITY_COLUMNS))
        result.insert(0, "frame", frames)
        return result
