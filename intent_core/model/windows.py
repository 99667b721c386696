"""Training windows from labelled recordings (paper II-D, "input preparation" and "reshaping").

A window is W consecutive frames of one track's features. Windows start at the track's first
frame and advance by the stride; the last frame of every window lies at least the horizon H
before the track's event frame (W = 20, stride 12 and H = 2 s = 50 frames at 25 Hz in the paper).

Padding: a track whose history before its last allowed end frame is shorter than W gives one
window ending there, padded at the front by repeating its first observed frame ("edge" padding).
Unlike zeros, a repeated frame is a plausible state (a vehicle standing where it was first seen),
and it stays a plausible input after standardisation. The inference API pads the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING, Any, Final

import numpy as np
import pandas as pd

from intent_core.constants import EXCLUDED_NONE
from intent_core.data.recording import Recording, track_runs
from intent_core.errors import IntentError
from intent_core.model.features import ENCODING_RAW, MANEUVER_CLASSES
from intent_core.model.settings import (
    MAX_INPUT_BINS,
    NORMALISATION_QUANTILE,
    NORMALISATION_STANDARD,
    NORMALISATIONS,
    SPLIT_BY_TRACK,
    SPLIT_RANDOM_WINDOW,
    SPLITS,
)

if TYPE_CHECKING:
    from intent_core.model.settings import WindowConfig


@dataclass
class WindowSet:
    """N windows. ``features`` (N, W, F) float32 in dataset units; ``label`` (N,) class index into
    MANEUVER_CLASSES; the rest (N,) trace every window back to its track and frame."""

    features: np.ndarray
    label: np.ndarray
    recording_id: np.ndarray
    track_id: np.ndarray
    end_frame: np.ndarray
    time_to_event_s: np.ndarray
    padded_frames: np.ndarray
    columns: tuple[str, ...] = field(default=())

    def __len__(self) -> int:
        return len(self.label)

    def subset(self, index: np.ndarray) -> WindowSet:
        """The windows at ``index`` (a boolean mask or positions)."""
        return WindowSet(
            features=self.features[index],
            label=self.label[index],
            recording_id=self.recording_id[index],
            track_id=self.track_id[index],
            end_frame=self.end_frame[index],
            time_to_event_s=self.time_to_event_s[index],
            padded_frames=self.padded_frames[index],
            columns=self.columns,
        )

    def encoded(self, config: WindowConfig) -> WindowSet:
        """The same windows with ``features`` as the network's inputs (before standardisation)."""
        if config.encoding == ENCODING_RAW:
            return self
        return replace(self, features=config.encode(self.features), columns=config.input_names)

    @staticmethod
    def concat(sets: list[WindowSet], columns: tuple[str, ...], window_frames: int) -> WindowSet:
        """Several window sets as one (an empty set when there are none)."""
        if not sets:
            return WindowSet.empty(columns, window_frames)
        return WindowSet(
            features=np.concatenate([s.features for s in sets]),
            label=np.concatenate([s.label for s in sets]),
            recording_id=np.concatenate([s.recording_id for s in sets]),
            track_id=np.concatenate([s.track_id for s in sets]),
            end_frame=np.concatenate([s.end_frame for s in sets]),
            time_to_event_s=np.concatenate([s.time_to_event_s for s in sets]),
            padded_frames=np.concatenate([s.padded_frames for s in sets]),
            columns=columns,
        )

    @staticmethod
    def empty(columns: tuple[str, ...], window_frames: int) -> WindowSet:
        """No windows, with the given columns and window length."""
        nothing = np.zeros(0, dtype=np.int64)
        return WindowSet(
            features=np.zeros((0, window_frames, len(columns)), dtype=np.float32),
            label=nothing,
            recording_id=nothing,
            track_id=nothing,
            end_frame=nothing,
            time_to_event_s=np.zeros(0),
            padded_frames=nothing,
            columns=columns,
        )

    def class_counts(self) -> dict[str, int]:
        """Windows per maneuver class."""
        counts = np.bincount(self.label, minlength=len(MANEUVER_CLASSES))
        return {name: int(count) for name, count in zip(MANEUVER_CLASSES, counts, strict=True)}

    def track_keys(self) -> np.ndarray:
        """One int64 key per window identifying its (recording, track)."""
        return self.recording_id.astype(np.int64) * 1_000_000 + self.track_id.astype(np.int64)


def window_row_index(
    track_rows: np.ndarray, track_first_frame: np.ndarray, end_frames: np.ndarray, window_frames: int
) -> tuple[np.ndarray, np.ndarray]:
    """Row indices (N, W) of windows ending at ``end_frames``, edge-padded before the track start.

    ``track_rows`` (N,) is the row of each window's track's first frame and ``track_first_frame``
    (N,) that frame; a track's rows hold consecutive frames. Returns the indices and the number
    of padded frames per window (N,).
    """
    offsets = np.arange(-window_frames + 1, 1)
    frames = end_frames[:, None] + offsets[None, :]
    relative = frames - track_first_frame[:, None]
    padded = np.maximum(0, -relative.min(axis=1))
    return track_rows[:, None] + np.maximum(relative, 0), padded


def usable_labels(labels: pd.DataFrame) -> pd.DataFrame:
    """The rows of a labels table that give windows: kept tracks whose maneuver is straight, left
    or right and that have an event frame."""
    return labels[
        (labels["excluded"].fillna(EXCLUDED_NONE) == EXCLUDED_NONE)
        & labels["maneuver"].isin(MANEUVER_CLASSES)
        & labels["eventFrame"].notna()
    ]


def build_windows(recording: Recording, labels: pd.DataFrame, config: WindowConfig) -> WindowSet:
    """Windows of every kept track whose maneuver is straight, left or right and has an event frame.

    ``labels`` is a labels table (trackId, excluded, maneuver, eventFrame) of this recording.
    """
    columns = config.columns
    tracks = recording.tracks
    missing = [column for column in columns if column not in tracks.columns]
    if missing:
        why = "the junction-relative inputs come from the location's roadmap" if config.needs_roadmap else "the feature set reads them"
        raise IntentError(f"Recording {recording.recording_id:02d} has no column {', '.join(missing[:3])} ({why}).")
    usable = usable_labels(labels)
    if usable.empty or tracks.empty:
        return WindowSet.empty(columns, config.window_frames)

    track_ids = tracks["trackId"].to_numpy()
    starts, ends = track_runs(track_ids)
    start_of = pd.Series(starts, index=track_ids[starts])
    first_frame_of = pd.Series(tracks["frame"].to_numpy()[starts], index=track_ids[starts])
    last_frame_of = pd.Series(tracks["frame"].to_numpy()[ends], index=track_ids[starts])
    usable = usable[usable["trackId"].isin(start_of.index)]
    track = usable["trackId"].to_numpy()
    first = first_frame_of.reindex(track).to_numpy()
    row0 = start_of.reindex(track).to_numpy()
    event = usable["eventFrame"].to_numpy(dtype=np.int64)
    # A corrected event frame may lie past the track's end; windows never leave the track.
    last_end = np.minimum(event - config.horizon_frames(recording.meta.frame_rate_hz), last_frame_of.reindex(track).to_numpy())
    first_full_end = first + config.window_frames - 1
    # Full windows from the track start, every stride frames; otherwise one padded window.
    full_count = np.where(last_end >= first_full_end, (last_end - first_full_end) // config.stride_frames + 1, 0)
    count = np.where(full_count > 0, full_count, (last_end >= first).astype(np.int64))
    if count.sum() == 0:
        return WindowSet.empty(columns, config.window_frames)
    owner = np.repeat(np.arange(len(track)), count)
    step = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    end_frame = np.where(full_count[owner] > 0, first_full_end[owner] + step * config.stride_frames, last_end[owner])

    rows, padded = window_row_index(row0[owner], first[owner], end_frame, config.window_frames)
    values = tracks[list(columns)].to_numpy(dtype=np.float32)
    label_index = {name: index for index, name in enumerate(MANEUVER_CLASSES)}
    labels_per_track = usable["maneuver"].map(label_index).to_numpy(dtype=np.int64)
    return WindowSet(
        features=values[rows],
        label=labels_per_track[owner],
        recording_id=np.full(len(owner), recording.recording_id, dtype=np.int64),
        track_id=track[owner].astype(np.int64),
        end_frame=end_frame.astype(np.int64),
        time_to_event_s=(event[owner] - end_frame) / recording.meta.frame_rate_hz,
        padded_frames=padded.astype(np.int64),
        columns=columns,
    )


def split_train_val(windows: WindowSet, val_fraction: float, seed: int, split: str = SPLIT_BY_TRACK) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the training and validation windows.

    ``track`` (default) puts whole tracks on one side; ``random-window`` reproduces the paper's
    random window split, which lets overlapping windows of one track land on both sides.
    """
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in [0, 1), got {val_fraction}")
    if split not in SPLITS:
        raise ValueError(f"Unknown split {split!r} (expected one of {', '.join(SPLITS)}).")
    rng = np.random.default_rng(seed)
    count = len(windows)
    if split == SPLIT_RANDOM_WINDOW:
        order = rng.permutation(count)
        val_size = int(round(val_fraction * count))
        return np.sort(order[val_size:]), np.sort(order[:val_size])
    keys = windows.track_keys()
    unique_keys = np.unique(keys)
    shuffled = rng.permutation(unique_keys)
    val_keys = shuffled[: int(round(val_fraction * len(unique_keys)))]
    is_val = np.isin(keys, val_keys)
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)


def undersample_majority(labels: np.ndarray, seed: int) -> np.ndarray:
    """Indices that keep every window except a random part of the majority class, which is cut to
    the size of the next largest class (training data only)."""
    counts = np.bincount(labels, minlength=len(MANEUVER_CLASSES))
    present = np.flatnonzero(counts)
    if len(present) < 2:
        return np.arange(len(labels))
    order = np.argsort(counts)[::-1]
    majority, runner_up = order[0], counts[order[1]]
    rng = np.random.default_rng(seed)
    majority_rows = np.flatnonzero(labels == majority)
    kept_majority = rng.choice(majority_rows, size=runner_up, replace=False)
    return np.sort(np.concatenate([np.flatnonzero(labels != majority), kept_majority]))


QUANTILE_POINTS: Final[int] = 201
"""Quantiles kept per feature (every 0.5 percentile)."""
MAX_QUANTILE_POINTS: Final[int] = 1001
_QUANTILE_FIT_ROWS: Final[int] = 1_000_000
"""Frames the quantiles are fitted on at most (an even subsample beyond): a bound on the sort."""


@dataclass(frozen=True)
class Standardiser:
    """Per-feature mean and standard deviation, fitted on training windows only; with
    ``quantiles`` (F rows of Q ascending values) each feature is first mapped onto [0, 1] through
    them (:data:`NORMALISATION_QUANTILE`) and the mean and deviation are those of the mapped values.
    With ``bins`` B as well, each feature's level u in [0, 1] is also cut into B piecewise-linear
    bins, ``clip(B * u - b, 0, 1)`` for b = 0..B-1 (Gorishniy et al., "On Embeddings for Numerical
    Features in Tabular Deep Learning", NeurIPS 2022): at the training quantiles b / B, the places a
    tree would split, each bin turns on, so a network reads a threshold without learning one from a
    single scalar (it had learnt junction-specific mixes of the raw values instead)."""

    mean: tuple[float, ...]
    std: tuple[float, ...]
    quantiles: tuple[tuple[float, ...], ...] = ()
    bins: int = 0

    @classmethod
    def fit(
        cls, features: np.ndarray, normalisation: str = NORMALISATION_STANDARD, raw_columns: tuple[int, ...] = (), bins: int = 0
    ) -> Standardiser:
        """Fit on (N, W, F) windows; a constant feature gets std 1 so it maps to 0. The features
        ``raw_columns`` (values in [0, 1], such as the exits' presence that ``exit_mask`` reads)
        pass unchanged: mean 0, std 1 and, with quantiles, the identity's. ``bins`` needs the
        quantile normalisation."""
        if normalisation not in NORMALISATIONS:
            raise ValueError(f"Unknown normalisation {normalisation!r} (expected one of {', '.join(NORMALISATIONS)}).")
        if bins and normalisation != NORMALISATION_QUANTILE:
            raise ValueError(f"Input bins need the quantile normalisation, got {normalisation!r}.")
        raw = list(raw_columns)
        flat = features.reshape(-1, features.shape[-1]).astype(np.float64)
        quantiles: tuple[tuple[float, ...], ...] = ()
        if normalisation == NORMALISATION_QUANTILE and len(flat):
            sample = flat[:: max(1, len(flat) // _QUANTILE_FIT_ROWS)]
            table = np.quantile(sample, np.linspace(0.0, 1.0, QUANTILE_POINTS), axis=0).T
            table[raw] = np.linspace(0.0, 1.0, QUANTILE_POINTS)
            quantiles = tuple(tuple(float(v) for v in row) for row in table)
            flat = _through_quantiles(flat, _quantile_steps(table))
        mean = flat.mean(axis=0) if len(flat) else np.zeros(features.shape[-1])
        std = flat.std(axis=0) if len(flat) else np.ones(features.shape[-1])
        std = np.where(std > 1e-9, std, 1.0)
        mean[raw], std[raw] = 0.0, 1.0
        return cls(mean=tuple(float(m) for m in mean), std=tuple(float(s) for s in std), quantiles=quantiles, bins=bins if quantiles else 0)

    @cached_property
    def _steps(self) -> list[tuple[np.ndarray, np.ndarray]]:
        # Once per standardiser, not on every transform (playback transforms every stretch).
        return _quantile_steps(np.asarray(self.quantiles, dtype=np.float64))

    @property
    def normalisation(self) -> str:
        """:data:`NORMALISATION_QUANTILE` with quantiles, else :data:`NORMALISATION_STANDARD`."""
        return NORMALISATION_QUANTILE if self.quantiles else NORMALISATION_STANDARD

    def transform(self, features: np.ndarray) -> np.ndarray:
        """Standardised copies (float32) of features (..., F): (..., F * (1 + bins)), the F
        standardised features and then, with ``bins``, each feature's bins in turn, centred on 0
        (-1 off, 1 on)."""
        if self.quantiles:
            features = _through_quantiles(features, self._steps)
        mean = np.asarray(self.mean, dtype=np.float32)
        std = np.asarray(self.std, dtype=np.float32)
        if not self.bins:
            return ((features - mean) / std).astype(np.float32)
        count = len(self.mean)
        inputs = np.empty((*features.shape[:-1], count * (1 + self.bins)), dtype=np.float32)
        inputs[..., :count] = (features - mean) / std
        # 2 * clip(B*u - b, 0, 1) - 1 as clip(2B*u - (2b + 1), -1, 1), written into the output over
        # rows of F*B values (a broadcast over rows of B was 3.5x slower: numpy's inner loops were 8 long).
        binned = inputs[..., count:]
        repeated = np.repeat(np.asarray(features, dtype=np.float32) * np.float32(2 * self.bins), self.bins, axis=-1)
        np.subtract(repeated, self._bin_offsets, out=binned)
        np.clip(binned, -1.0, 1.0, out=binned)
        return inputs

    @cached_property
    def _bin_offsets(self) -> np.ndarray:
        """2b + 1 for each feature's bins b = 0..B-1 in turn: (F * B,)."""
        return np.tile(2 * np.arange(self.bins, dtype=np.float32) + 1, len(self.mean))

    def to_dict(self) -> dict[str, Any]:
        """config.json's ``normalisation`` (``quantiles`` only when it has them)."""
        data: dict[str, Any] = {"mean": list(self.mean), "std": list(self.std)}
        if self.quantiles:
            data["quantiles"] = [list(row) for row in self.quantiles]
        if self.bins:
            data["bins"] = self.bins
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Standardiser:
        """Inverse of :meth:`to_dict`; ValueError for non-finite or non-positive values, or
        quantiles that are not one ascending, finite row per feature."""
        mean, std = tuple(float(v) for v in data["mean"]), tuple(float(v) for v in data["std"])
        if len(mean) != len(std) or not all(np.isfinite(mean)) or not all(np.isfinite(s) and s > 0 for s in std):
            raise ValueError(f"normalisation needs as many finite means as positive, finite deviations, got {list(mean)} and {list(std)}")
        raw = data.get("quantiles") or []
        if not isinstance(raw, list) or not all(isinstance(row, list) for row in raw):
            raise ValueError("normalisation's quantiles must be a list of lists of numbers, one per feature")
        quantiles = tuple(tuple(float(v) for v in row) for row in raw)
        if quantiles:
            widths = {len(row) for row in quantiles}
            table = np.asarray(quantiles, dtype=np.float64) if len(widths) == 1 else np.zeros((0, 0))
            if (
                len(quantiles) != len(mean)
                or len(widths) != 1
                or not 2 <= table.shape[1] <= MAX_QUANTILE_POINTS
                or not np.isfinite(table).all()
                or (np.diff(table, axis=1) < 0).any()
            ):
                raise ValueError(
                    f"normalisation's quantiles must be {len(mean)} rows (one per feature) of 2 to {MAX_QUANTILE_POINTS} "
                    "finite, ascending values"
                )
        bins = data.get("bins", 0)
        if isinstance(bins, bool) or not isinstance(bins, int) or not 0 <= bins <= MAX_INPUT_BINS or (bins and not quantiles):
            raise ValueError(f"normalisation's bins must be an integer from 0 to {MAX_INPUT_BINS}, and need quantiles, got {bins!r}")
        return cls(mean=mean, std=std, quantiles=quantiles, bins=bins)


def _quantile_steps(table: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per feature of a quantiles ``table`` (F, Q), the distinct quantile values and the level in
    [0, 1] each maps to. Tied quantiles (a feature with few values) map to the middle of the levels
    they span, so a two-valued feature stays two values."""
    levels = np.linspace(0.0, 1.0, table.shape[1])
    steps = []
    for row in table:
        values, first, counts = np.unique(row, return_index=True, return_counts=True)
        steps.append((values, (levels[first] + levels[first + counts - 1]) / 2.0))
    return steps


def _through_quantiles(features: np.ndarray, steps: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Features (..., F) mapped onto [0, 1] through their :func:`_quantile_steps`: piecewise
    linear between quantiles, constant beyond the ends."""
    mapped = np.empty(features.shape, dtype=np.float64)
    for column, (values, middle) in enumerate(steps):
        mapped[..., column] = np.interp(features[..., column], values, middle) if len(values) > 1 else 0.5
    return mapped
