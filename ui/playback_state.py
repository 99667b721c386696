"""Playback state kept by the page between runs: the frame, whether it plays, the speed.

The browser player (``ui.player``) owns the clock while it plays and reports each change; the
page keeps the last report here, so a rerun, another page or a new stretch starts from it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Final

SPEEDS: Final[tuple[float, ...]] = (0.5, 1.0, 2.0, 4.0, 8.0)


@dataclass(frozen=True)
class PlaybackState:
    """The position the browser last reported (or the page set)."""

    frame: int = 0
    playing: bool = False
    speed: float = 1.0


def clamp_frame(frame: int, num_frames: int) -> int:
    """``frame`` kept inside the recording."""
    return int(min(max(frame, 0), max(num_frames - 1, 0)))


def jump_to_time(state: PlaybackState, time_s: float, frame_rate_hz: float, num_frames: int) -> PlaybackState:
    """Paused at ``time_s`` seconds into the recording."""
    return replace(state, frame=clamp_frame(int(round(time_s * frame_rate_hz)), num_frames), playing=False)
