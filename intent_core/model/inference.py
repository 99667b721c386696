"""Predictions of a trained model: batched probabilities, per-frame playback predictions, and the
per-track and per-window predictions the Review page shows."""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Final

import numpy as np
import pandas as pd
import torch

from intent_core.constants import EXCLUDED_NONE
from intent_core.data.recording import Recording, track_runs
from intent_core.data.resample import resample_recording, resampled_note
from intent_core.errors import IntentError
from intent_core.labelling.vfa import exclusion_reasons
from intent_core.model.features import MANEUVER_CLASSES, PROBABILITY_COLUMNS
from intent_core.model.junction import model_junction_columns, past_exit, with_junction_columns
from intent_core.model.windows import WindowSet, build_windows, usable_labels, window_row_index

if TYPE_CHECKING:
    from intent_core.model.checkpoint import IntentModel
    from intent_core.roadmap import Roadmap

KEPT_WINDOW_FRAMES: Final[int] = 3000
"""Per-frame predictions kept for the browser player (two minutes at 25 Hz)."""


class RecordingPredictor:
    """Batched predictions over one recording, at the recording's own frames.

    A recording at another frame rate than the model's is resampled to the model's rate inside
    (``notes`` says so); frames asked for and returned are always the recording's own.

    With the location's ``roadmap``, a vehicle gets no prediction at the frames after it reached
    an exit road (its maneuver has happened); a model of junction-relative inputs needs it.
    """

    def __init__(self, model: IntentModel, recording: Recording, excluded: pd.Series | None = None, roadmap: Roadmap | None = None) -> None:
        self.model = model
        self.source_recording = recording
        self.source_hz = recording.meta.frame_rate_hz
        self.model_hz = model.window.frame_rate_hz
        reasons = exclusion_reasons(recording.tracks, recording.tracks_meta) if excluded is None else excluded
        resampled = resample_recording(recording, self.model_hz)
        self.notes = [resampled_note(self.source_hz, self.model_hz)] if self.source_hz != self.model_hz else []
        # Only the eligible vehicles' rows: no window ever reads the others, and the junction
        # inputs of every row cost seconds at 4M rows (parked cars and pedestrians are most of them).
        all_ids = resampled.tracks["trackId"].to_numpy()
        starts, _ = track_runs(all_ids)
        kept_ids = all_ids[starts][reasons.reindex(all_ids[starts]).fillna(EXCLUDED_NONE).to_numpy() == EXCLUDED_NONE]
        if model.window.needs_roadmap:
            if roadmap is None:
                raise IntentError(
                    f"This model reads the junction from the location's roadmap, and location {recording.location_id} has none: "
                    "draw its roads on the Roads page (or start them from its map)."
                )
            # The traffic lines are the whole recording's, as Review's are: a track excluded by
            # hand changes no other track's inputs.
            self.recording = with_junction_columns(resampled, roadmap, kept_ids, model_junction_columns(model.window.columns))
        else:
            keep = np.isin(all_ids, kept_ids)
            self.recording = resampled if keep.all() else replace(resampled, tracks=resampled.tracks[keep].reset_index(drop=True))
        tracks = self.recording.tracks
        # Per row: the maneuver has happened (no roadmap: never known, so never hidden).
        self.past_exit = past_exit(tracks, roadmap) if roadmap is not None else np.zeros(len(tracks), dtype=bool)
        # The feature columns themselves (no copy of the rows): a window gathers its rows from them.
        self.feature_columns = [tracks[column].to_numpy() for column in model.window.columns]
        track_ids = tracks["trackId"].to_numpy()
        frames = tracks["frame"].to_numpy()
        starts, ends = track_runs(track_ids)
        self.track_ids = track_ids[starts]
        self.start_rows = starts
        self.first_frames = frames[starts]  # at the model's rate
        self.last_frames = frames[ends]
        if resampled is recording:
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

    def _pending(self, positions: np.ndarray, source_frames: np.ndarray) -> np.ndarray:
        """Boolean (N,): the vehicle at each position (N,) has not reached its exit road by the
        recording frame beside it (N,), visible there."""
        if not self.past_exit.any() or not len(positions):
            return np.ones(len(positions), dtype=bool)
        rows = self.start_rows[positions] + (self._model_frames(positions, source_frames) - self.first_frames[positions])
        return np.asarray(~self.past_exit[rows])

    def _probabilities(self, positions: np.ndarray, source_frames: np.ndarray) -> np.ndarray:
        end_frames = self._model_frames(positions, source_frames)
        rows, _ = window_row_index(self.start_rows[positions], self.first_frames[positions], end_frames, self.model.window.window_frames)
        with torch.inference_mode():
            return self.model.predict_raw(self.features_at(rows))

    def features_at(self, rows: np.ndarray) -> np.ndarray:
        """The raw features (N, W, F) float32 of the tracks rows ``rows`` (N, W)."""
        features = np.empty((*rows.shape, len(self.feature_columns)), dtype=np.float32)
        for index, column in enumerate(self.feature_columns):
            features[..., index] = column[rows]
        return features

    def visible_at(self, frame: int) -> np.ndarray:
        """Positions (into the eligible tracks) of the vehicles present at recording ``frame`` that
        have not yet reached their exit road."""
        positions = np.flatnonzero((self.source_first <= frame) & (self.source_last >= frame))
        return np.asarray(positions[self._pending(positions, np.full(len(positions), frame))])

    def frame_probabilities(self, frame: int) -> pd.DataFrame:
        """trackId and p_straight/p_left/p_right of every eligible vehicle visible at ``frame``,
        each from its last W frames (edge-padded when it has fewer)."""
        positions = self.visible_at(frame)
        probabilities = (
            self._probabilities(positions, np.full(len(positions), frame)) if len(positions) else np.zeros((0, len(MANEUVER_CLASSES)))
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
        pending = self._pending(positions, frames[frame_index])
        frame_index, positions = frame_index[pending], positions[pending]
        end_frames = frames[frame_index]
        probabilities = self._probabilities(positions, end_frames) if len(positions) else np.zeros((0, len(MANEUVER_CLASSES)))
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


class FramePredictions:
    """Per-frame probabilities of one predictor for the browser player, kept for the frames asked
    for recently (stretches overlap, so most of a new stretch is known already). Safe to share
    between the app's sessions (a refreshed tab finds its predictions computed)."""

    def __init__(self, predictor: RecordingPredictor, num_frames: int):
        self.predictor = predictor
        self.num_frames = num_frames
        self._frames: OrderedDict[int, tuple[np.ndarray, np.ndarray]] = OrderedDict()
        self._timelines: dict[tuple[int, int], pd.DataFrame] = {}
        self._lock = threading.Lock()

    def window(self, frames: np.ndarray, kept_frames: int = KEPT_WINDOW_FRAMES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """frame (R,), trackId (R,) and probabilities (R, classes) of every eligible vehicle visible
        at each of ``frames`` (ascending), frame by frame. Only frames not asked for recently are
        computed, in one batch: the browser player asks for overlapping stretches of frames, at
        every n-th frame when it plays fast."""
        with self._lock:
            return self._window(np.asarray(frames, dtype=np.int64), kept_frames)

    def _window(self, frames: np.ndarray, kept_frames: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        missing = [int(frame) for frame in frames if int(frame) not in self._frames]
        if missing:
            computed = self.predictor.frames_probabilities(np.array(missing))
            computed_frames = computed["frame"].to_numpy()
            track_ids = computed["trackId"].to_numpy()
            probabilities = computed[list(PROBABILITY_COLUMNS)].to_numpy(dtype=np.float32)
            starts = np.searchsorted(computed_frames, missing, side="left")
            stops = np.searchsorted(computed_frames, missing, side="right")
            for frame, start, stop in zip(missing, starts, stops, strict=True):
                self._frames[frame] = (track_ids[start:stop], probabilities[start:stop])
        for frame in frames.tolist():
            self._frames.move_to_end(frame)
        while len(self._frames) > max(kept_frames, len(frames)):
            self._frames.popitem(last=False)
        parts = [self._frames[frame] for frame in frames.tolist()]
        counts = np.array([len(ids) for ids, _ in parts], dtype=np.int64)
        if not len(parts) or counts.sum() == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros((0, len(MANEUVER_CLASSES)), dtype=np.float32)
        return np.repeat(frames, counts), np.concatenate([ids for ids, _ in parts]), np.concatenate([p for _, p in parts])

    def timeline(self, track_id: int, stride_frames: int = 5) -> pd.DataFrame:
        """A track's probability timeline (see :meth:`RecordingPredictor.track_timeline`), kept."""
        key = (track_id, stride_frames)
        with self._lock:
            if key not in self._timelines:
                self._timelines[key] = self.predictor.track_timeline(track_id, stride_frames)
            return self._timelines[key]


def track_predictions(probabilities: np.ndarray, track_ids: np.ndarray, end_frames: np.ndarray) -> pd.DataFrame:
    """Per track, the prediction of its last window (the one closest to the horizon): trackId,
    predicted (a maneuver) and confidence. ``probabilities`` (N, classes); the others (N,)."""
    frame = pd.DataFrame({"trackId": track_ids, "end": end_frames, "index": np.arange(len(track_ids))})
    last = frame.sort_values(["trackId", "end"]).groupby("trackId").tail(1)
    chosen = probabilities[last["index"].to_numpy()]
    return pd.DataFrame(
        {
            "trackId": last["trackId"].to_numpy(),
            "predicted": np.array(MANEUVER_CLASSES)[chosen.argmax(axis=1)] if len(chosen) else np.array([], dtype=object),
            "confidence": chosen.max(axis=1) if len(chosen) else np.array([]),
        }
    )


def mispredicted_windows(windows: WindowSet, probabilities: np.ndarray) -> pd.DataFrame:
    """Every window whose prediction differs from its label, surest mistakes first."""
    predicted = probabilities.argmax(axis=1) if len(probabilities) else np.zeros(0, dtype=int)
    wrong = predicted != windows.label
    names = np.array(MANEUVER_CLASSES)
    table = pd.DataFrame(
        {
            "trackId": windows.track_id[wrong],
            "endFrame": windows.end_frame[wrong],
            "label": names[windows.label[wrong]],
            "predicted": names[predicted[wrong]],
            "confidence": probabilities[wrong].max(axis=1) if wrong.any() else np.zeros(0),
            "timeToEvent_s": np.round(windows.time_to_event_s[wrong], 2),
        }
    )
    return table.sort_values("confidence", ascending=False).reset_index(drop=True)


@dataclass(frozen=True)
class ReviewPredictions:
    """A model on one recording's current labels: every window with its probabilities, and per
    track the prediction of its last window before the horizon."""

    windows: WindowSet
    probabilities: np.ndarray
    """(N, classes), one row per window."""
    per_track: pd.DataFrame
    """trackId, predicted, confidence."""


def review_predictions(model: IntentModel, recording: Recording, labels: pd.DataFrame, roadmap: Roadmap | None = None) -> ReviewPredictions:
    """The model's predictions on the windows of ``labels`` (a labels table of ``recording``);
    a model of junction-relative inputs needs the location's ``roadmap``."""
    if model.window.needs_roadmap:
        if roadmap is None:
            raise IntentError(f"This model reads the junction from the location's roadmap, and location {recording.location_id} has none.")
        # Only the tracks that give windows: the junction inputs of every row (parked cars and
        # pedestrians are most of them) peaked the server at 4 GB on a recording of 4M rows.
        recording = with_junction_columns(
            recording, roadmap, usable_labels(labels)["trackId"].to_numpy(), model_junction_columns(model.window.columns)
        )
    windows = build_windows(recording, labels, model.window)
    empty = np.zeros((0, len(MANEUVER_CLASSES)), dtype=np.float32)
    probabilities = model.predict_raw(windows.features) if len(windows) else empty
    return ReviewPredictions(windows, probabilities, track_predictions(probabilities, windows.track_id, windows.end_frame))


def labels_fingerprint(labels: pd.DataFrame) -> int:
    """A number that changes whenever a labels table's windows would (maneuver, event, exclusion)."""
    return int(pd.util.hash_pandas_object(labels[["trackId", "maneuver", "eventFrame", "excluded"]], index=False).sum())
