"""Playback state and its transitions: pure functions, so the page stays thin and testable."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Final

SPEEDS: Final[tuple[float, ...]] = (0.5, 1.0, 2.0, 4.0, 8.0)
TICK_S: Final[float] = 0.07
"""Pause between map updates while playing; with ~25 ms of work each, about 10 updates per second."""


@dataclass(frozen=True)
class PlaybackState:
    """``anchor_*``: the frame and clock time where playing (re)started, so the position follows
    the clock exactly whatever the update rate."""

    frame: int = 0
    playing: bool = False
    speed: float = 1.0
    anchor_frame: int | None = None
    anchor_s: float | None = None


def clamp_frame(frame: int, num_frames: int) -> int:
    """``frame`` kept inside the recording."""
    return int(min(max(frame, 0), max(num_frames - 1, 0)))


def unanchored(state: PlaybackState, **changes: object) -> PlaybackState:
    """``state`` with ``changes``, to be re-anchored at the next tick."""
    return replace(state, anchor_frame=None, anchor_s=None, **changes)


def advance(state: PlaybackState, now_s: float, frame_rate_hz: float, num_frames: int) -> PlaybackState:
    """One tick: the frame the clock says, at the state's speed; stop at the last frame."""
    if not state.playing:
        return unanchored(state)
    if state.anchor_frame is None or state.anchor_s is None:
        return replace(state, anchor_frame=state.frame, anchor_s=now_s)
    elapsed = max(now_s - state.anchor_s, 0.0)
    frame = clamp_frame(state.anchor_frame + int(elapsed * frame_rate_hz * state.speed), num_frames)
    return replace(state, frame=frame, playing=frame < num_frames - 1)


def toggle_play(state: PlaybackState, num_frames: int) -> PlaybackState:
    """Play from the start again when at the end; otherwise play or pause."""
    if not state.playing and state.frame >= num_frames - 1:
        return unanchored(state, frame=0, playing=True)
    return unanchored(state, playing=not state.playing)


def step(state: PlaybackState, frames: int, num_frames: int) -> PlaybackState:
    """Step ``frames`` (pauses)."""
    return unanchored(state, frame=clamp_frame(state.frame + frames, num_frames), playing=False)


def jump_to_time(state: PlaybackState, time_s: float, frame_rate_hz: float, num_frames: int) -> PlaybackState:
    """Jump to ``time_s`` seconds into the recording."""
    return unanchored(state, frame=clamp_frame(int(round(time_s * frame_rate_hz)), num_frames))


def format_time(frame: int, frame_rate_hz: float) -> str:
    """``m:ss.ss`` of a frame."""
    seconds = frame / frame_rate_hz
    return f"{int(seconds // 60):d}:{seconds % 60:05.2f}"
