"""Per-frame arrays for playback, computed once per recording.

Rows are ordered by frame once; a frame's agents are then one slice. Nothing filters the whole
recording per frame. The browser player draws the boxes, trails and arrows (``ui/player``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pandas as pd

from intent_core.constants import ROAD_UNKNOWN
from intent_core.data.agents import agent_type_of_tracks, is_vulnerable
from intent_core.data.recording import Recording


@dataclass(frozen=True)
class FrameAgents:
    """The agents of one frame; every array has shape (A,)."""

    frame: int
    track_id: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    heading_deg: np.ndarray
    length_m: np.ndarray
    width_m: np.ndarray
    speed_mps: np.ndarray
    agent_class: np.ndarray
    """The dataset's own class names (shown and filtered by)."""
    agent_type: np.ndarray
    """The canonical :class:`~intent_core.data.agents.AgentType` values (drawn by)."""
    road: np.ndarray
    excluded: np.ndarray

    def __len__(self) -> int:
        return len(self.track_id)

    def subset(self, mask: np.ndarray) -> FrameAgents:
        return FrameAgents(self.frame, *(getattr(self, name)[mask] for name in _ARRAY_FIELDS))

    @property
    def is_vru(self) -> np.ndarray:
        return is_vulnerable(self.agent_type)


_ARRAY_FIELDS = (
    "track_id",
    "x_m",
    "y_m",
    "heading_deg",
    "length_m",
    "width_m",
    "speed_mps",
    "agent_class",
    "agent_type",
    "road",
    "excluded",
)


class PlaybackScene:
    """A recording prepared for playback. ``roads`` (per tracks row, a categorical or any array of
    names) and ``excluded`` (per track) are optional; without them every road is ``unknown`` and
    nothing is excluded.

    It keeps no copy of the rows: only their order by frame (int32) and a road code per row, and
    text (class, type, exclusion, road name) once per track or road. A frame's few agents are
    gathered from the recording's own columns when asked for, so a 4M-row recording costs about
    8 bytes a row instead of a sorted copy of every column."""

    def __init__(self, recording: Recording, roads: pd.Series | np.ndarray | None = None, excluded: pd.Series | None = None) -> None:
        tracks = recording.tracks
        self.recording = recording
        self.num_frames = recording.num_frames
        frames = tracks["frame"].to_numpy()
        self._order = np.argsort(frames, kind="stable").astype(np.int32 if len(frames) < 2**31 else np.int64)
        self._frame_starts = np.searchsorted(frames[self._order], np.arange(self.num_frames + 1))

        meta_ids = recording.tracks_meta["trackId"].to_numpy()
        by_id = np.argsort(meta_ids, kind="stable")
        self._meta_ids, self._meta_by_id = meta_ids, by_id
        self._track = {
            "agent_class": recording.tracks_meta["class"].astype(str).to_numpy(dtype=object),
            "agent_type": agent_type_of_tracks(recording.tracks_meta).to_numpy(dtype=object),
            "excluded": (
                excluded.reindex(meta_ids).fillna("").astype(str).to_numpy(dtype=object)
                if excluded is not None
                else np.full(len(meta_ids), "", dtype=object)
            ),
        }
        if roads is None:
            road_codes, self._road_names = np.zeros(len(tracks), dtype=np.int8), np.array([ROAD_UNKNOWN], dtype=object)
        else:
            categorical = (
                roads.array
                if isinstance(roads, pd.Series) and isinstance(roads.dtype, pd.CategoricalDtype)
                else pd.Categorical(np.asarray(roads))
            )
            road_codes = np.asarray(categorical.codes)
            # A missing road (code -1) reads as the last name: unknown.
            self._road_names = np.asarray([*categorical.categories.astype(str), ROAD_UNKNOWN], dtype=object)
            if (road_codes < 0).any():
                road_codes = np.where(road_codes < 0, len(self._road_names) - 1, road_codes)
        self._road_codes_by_row = road_codes
        self._columns = {
            "track_id": tracks["trackId"].to_numpy(),
            "x_m": tracks["xCenter"].to_numpy(),
            "y_m": tracks["yCenter"].to_numpy(),
            "heading_deg": tracks["heading"].to_numpy(),
            "length_m": tracks["length"].to_numpy(),
            "width_m": tracks["width"].to_numpy(),
            "x_velocity": tracks["xVelocity"].to_numpy(),
            "y_velocity": tracks["yVelocity"].to_numpy(),
        }

    def road_of_rows(self, rows: np.ndarray) -> np.ndarray:
        """Road labels of tracks rows by their position in ``recording.tracks``."""
        return np.asarray(self._road_names[self._road_codes_by_row[rows]])

    def agents_at(self, frame: int) -> FrameAgents:
        frame = int(np.clip(frame, 0, max(self.num_frames - 1, 0)))
        rows = self._order[self._frame_starts[frame] : self._frame_starts[frame + 1]]
        column = self._columns
        track_id = column["track_id"][rows]
        tracks = self._meta_by_id[np.searchsorted(self._meta_ids, track_id, sorter=self._meta_by_id)]
        return FrameAgents(
            frame,
            track_id=track_id,
            x_m=column["x_m"][rows],
            y_m=column["y_m"][rows],
            heading_deg=column["heading_deg"][rows],
            length_m=column["length_m"][rows],
            width_m=column["width_m"][rows],
            speed_mps=np.hypot(column["x_velocity"][rows], column["y_velocity"][rows]),
            agent_class=self._track["agent_class"][tracks],
            agent_type=self._track["agent_type"][tracks],
            road=self.road_of_rows(rows),
            excluded=self._track["excluded"][tracks],
        )

    @cached_property
    def frame_rate_hz(self) -> float:
        return self.recording.meta.frame_rate_hz
