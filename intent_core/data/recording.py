"""Dataset-independent in-memory form of one recording."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from intent_core.background import meters_to_background_px
from intent_core.data.agents import AGENT_TYPE_COLUMN, agent_types, is_vulnerable


@dataclass(frozen=True)
class RecordingMeta:
    """The one-row ``recordingMeta`` file, typed.

    ``extra`` keeps the columns this project does not use, so nothing in the source is dropped.
    """

    recording_id: int
    location_id: int
    frame_rate_hz: float
    speed_limit_mps: float
    weekday: str
    start_time: str
    duration_s: float
    num_tracks: int
    num_vehicles: int
    num_vrus: int
    lat_location: float
    lon_location: float
    x_utm_origin: float
    y_utm_origin: float
    ortho_px_to_meter: float
    extra: dict[str, object] = field(default_factory=dict)
    background_scale_down: float = 1.0
    """Background pixels per ortho pixel, a fact of the dataset (inD: 12), set by its adapter."""
    background_origin_m: tuple[float, float] = (0.0, 0.0)
    """Dataset position of the background's top-left corner: (0, 0) for levelX orthophotos; a map
    drawn from lanelet2 (INTERACTION) starts where the map does."""

    @property
    def background_m_per_px(self) -> float:
        """Metres per pixel of the (downscaled) background image."""
        return self.ortho_px_to_meter * self.background_scale_down


@dataclass
class Recording:
    """One recording: its meta, the per-track meta, the per-frame tracks and the background.

    ``tracks`` has one row per (trackId, frame), sorted by trackId then frame, with the inD column
    names (xCenter, yCenter, heading, ...). ``tracks_meta`` has one row per trackId, sorted, with
    the dataset's ``class`` and the canonical ``agentType`` (added from ``class`` by canonical
    name when an adapter did not set it).
    """

    meta: RecordingMeta
    tracks_meta: pd.DataFrame
    tracks: pd.DataFrame
    background_path: Path | None = None
    source_dir: Path | None = None
    warnings: list[str] = field(default_factory=list)
    """Problems the recording loads despite (a broken background image, no tracks): shown to the user."""
    dataset: str = ""
    """The registry name of the adapter that loaded it."""
    key: str = ""
    """Its own name in the dataset (inD: ``"07"``; INTERACTION: ``"<scenario>/NNN"``): with
    ``dataset``, what the recording is known by; empty for one made in memory."""

    def __post_init__(self) -> None:
        if AGENT_TYPE_COLUMN not in self.tracks_meta.columns:
            self.tracks_meta = self.tracks_meta.assign(**{AGENT_TYPE_COLUMN: agent_types(self.tracks_meta["class"])})

    @property
    def recording_id(self) -> int:
        """The recording's id."""
        return self.meta.recording_id

    @property
    def location_id(self) -> int:
        """The id of the location it was recorded at."""
        return self.meta.location_id

    @property
    def num_frames(self) -> int:
        """Frames spanned by the tracks (last frame + 1, since frames are 0-based)."""
        if self.tracks.empty:
            return 0
        return int(self.tracks["frame"].max()) + 1

    @property
    def duration_s(self) -> float:
        """Length in seconds, from the frame count and rate."""
        return self.num_frames / self.meta.frame_rate_hz

    def class_counts(self) -> dict[str, int]:
        """Number of tracks per class, most frequent first."""
        counts = self.tracks_meta["class"].value_counts()
        return {str(name): int(n) for name, n in counts.items()}

    @property
    def num_vrus(self) -> int:
        """Number of vulnerable road users (pedestrians and cyclists) among the tracks."""
        return int(is_vulnerable(self.tracks_meta[AGENT_TYPE_COLUMN].to_numpy()).sum())

    @cached_property
    def background_image(self) -> np.ndarray | None:
        """The background as an (H, W, 3) uint8 array, or None when the recording has none."""
        if self.background_path is None:
            return None
        from PIL import Image, UnidentifiedImageError

        try:
            with Image.open(self.background_path) as image:
                return np.asarray(image.convert("RGB"))
        except (OSError, UnidentifiedImageError, ValueError, Image.DecompressionBombError) as error:
            # The header passed the loader's check but the pixels do not decode (a truncated file).
            self.warnings.append(f"{self.background_path.name}: not a readable PNG image ({error}); the map is drawn without it.")
            return None

    def to_background_px(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel position on this recording's background of dataset positions (metres)."""
        return meters_to_background_px(x_m, y_m, self.meta.background_m_per_px, self.meta.background_origin_m)


def track_runs(track_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and last row index of each track in rows sorted by track (each track one run).

    ``track_ids`` (R,) -> (starts (K,), ends (K,)) for the K tracks, int64; empty for no rows.
    """
    if len(track_ids) == 0:
        nothing = np.zeros(0, dtype=np.int64)
        return nothing, nothing
    starts = np.flatnonzero(np.concatenate([[True], track_ids[1:] != track_ids[:-1]]))
    ends = np.concatenate([starts[1:], [len(track_ids)]]) - 1
    return starts, ends


def grouped_gradient(values: np.ndarray, group: np.ndarray) -> np.ndarray:
    """``np.gradient`` within each run of equal ``group`` values (rows sorted by group), shape (N,).

    Central differences inside a run, one-sided at its ends, 0 for a run of one row.
    """
    n = len(values)
    if n == 0:
        return values.astype(float)
    same_prev = np.zeros(n, dtype=bool)
    same_next = np.zeros(n, dtype=bool)
    same_prev[1:] = group[1:] == group[:-1]
    same_next[:-1] = same_prev[1:]
    previous = np.where(same_prev, np.roll(values, 1), values)
    following = np.where(same_next, np.roll(values, -1), values)
    span = same_prev.astype(float) + same_next.astype(float)
    return np.where(span > 0, (following - previous) / np.maximum(span, 1.0), 0.0)


def tracks_meta_from_tracks(tracks: pd.DataFrame, recording_id: int) -> pd.DataFrame:
    """The per-track columns of a ``tracksMeta`` file, from a tracks table, one row per track.

    ``tracks`` (R rows) needs trackId, frame, width and length; the result has recordingId,
    trackId, initialFrame, finalFrame, numFrames, width and length, sorted by trackId (no class:
    each dataset knows its own).
    """
    grouped = tracks.groupby("trackId", sort=True)
    frames = grouped["frame"]
    return pd.DataFrame(
        {
            "recordingId": recording_id,
            "trackId": frames.min().index.to_numpy(),
            "initialFrame": frames.min().to_numpy(),
            "finalFrame": frames.max().to_numpy(),
            "numFrames": frames.size().to_numpy(),
            "width": grouped["width"].first().to_numpy(dtype=float),
            "length": grouped["length"].first().to_numpy(dtype=float),
        }
    )
