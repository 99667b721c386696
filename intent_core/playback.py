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
    """A recording prepared for playback. ``roads`` (per tracks row) and ``excluded`` (per track)
    are optional; without them every road is ``unknown`` and nothing is excluded."""

    def __init__(self, recording: Recording, roads: pd.Series | np.ndarray | None = None, excluded: pd.Series | None = None) -> None:
        tracks = recording.tracks
        self.recording = recording
        self.num_frames = recording.num_frames
        frames = tracks["frame"].to_numpy()
        order = np.argsort(frames, kind="stable")
        self._frame_starts = np.searchsorted(frames[order], np.arange(self.num_frames + 1))
        classes = tracks["trackId"].map(recording.tracks_meta.set_index("trackId")["class"]).astype(str).to_numpy()
        types = tracks["trackId"].map(agent_type_of_tracks(recording.tracks_meta)).astype(str).to_numpy()
        road = np.asarray(roads, dtype=object) if roads is not None else np.full(len(tracks), ROAD_UNKNOWN, dtype=object)
        excluded_rows = (
            tracks["trackId"].map(excluded).fillna("").astype(str).to_numpy(dtype=object)
            if excluded is not None
            else np.full(len(tracks), "", dtype=object)
        )
        self._road_by_row = road
        self._rows = {
            "track_id": tracks["trackId"].to_numpy()[order],
            "frame": frames[order],
            "x_m": tracks["xCenter"].to_numpy()[order],
            "y_m": tracks["yCenter"].to_numpy()[order],
            "heading_deg": tracks["heading"].to_numpy()[order],
            "length_m": tracks["length"].to_numpy()[order],
            "width_m": tracks["width"].to_numpy()[order],
            "speed_mps": np.hypot(tracks["xVelocity"].to_numpy(), tracks["yVelocity"].to_numpy())[order],
            "agent_class": classes[order],
            "agent_type": types[order],
            "road": road[order],
            "excluded": excluded_rows[order],
        }

    def road_of_rows(self, rows: np.ndarray) -> np.ndarray:
        """Road labels of tracks rows by their position in ``recording.tracks``."""
        return self._road_by_row[rows]

    def agents_at(self, frame: int) -> FrameAgents:
        frame = int(np.clip(frame, 0, max(self.num_frames - 1, 0)))
        start, stop = self._frame_starts[frame], self._frame_starts[frame + 1]
        return FrameAgents(frame, *(self._rows[name][start:stop] for name in _ARRAY_FIELDS))

    @cached_property
    def frame_rate_hz(self) -> float:
        return self.recording.meta.frame_rate_hz
