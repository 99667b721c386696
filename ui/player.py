"""The browser player: the server sends a stretch of frames, the browser animates it.

A Streamlit rerun per frame caps playback at about ten updates a second and loses clicks to the
timed reruns. Here the page sends the agents of a few seconds of frames (every n-th frame when
playing fast) to a small custom component (``player.js``, a canvas). The browser plays them at
its own frame rate, draws boxes, trails, ids and intention arrows, answers hover and click at
once and handles the keys itself. It talks back only when something happens: play, pause, a step
or a seek (with the exact frame shown), a click (track and frame), or when its stretch is about to
run out (the page then sends the next one). What it reports is what the server knows for the
timelines, so the frame shown and the frame the server uses never differ.

The packing below is pure (numpy in; a JSON-ready dict and a table of typed columns out, which
Streamlit sends as Arrow) and unit-tested; the page only calls it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np
import pandas as pd

from intent_core.constants import EXCLUDED_NONE
from intent_core.model.features import MANEUVER_CLASSES, PROBABILITY_COLUMNS
from intent_core.playback import PlaybackScene
from ui.map_style import (
    AGENT_COLOURS,
    ARROW_LENGTH_PER_CONFIDENCE_M,
    ARROW_MIN_LENGTH_M,
    INTENTION_COLOURS,
    INTENTION_TURN_DEG,
    OTHER_AGENT_COLOUR,
)

if TYPE_CHECKING:  # torch is imported only where a model runs
    from intent_core.model.inference import FramePredictions

PLAYER_DIR: Final[Path] = Path(__file__).with_name("player")
WINDOW_AHEAD_S: Final[float] = 6.0
"""Recording time one stretch holds ahead of the current frame, at x1 (scaled by the speed)."""
PREDICTION_EVERY_FRAMES: Final[int] = 5
"""While playing, the model runs on every 5th frame (0.2 s at 25 Hz); paused, on the frame shown too."""
MAX_TRAIL_S: Final[float] = 5.0
NO_PREDICTION: Final[int] = -1
PREDICTION_BUDGET_WINDOWS: Final[int] = 1500
"""Most vehicle windows the model runs on for one stretch (about 0.5 s of both cores for the shipped
three-network ensemble): in a dense scene the stretch gets predictions for the frame shown and as
far ahead as fit, and the rest comes with the next stretch, instead of the map waiting seconds."""
PAUSED_PREDICTION_BUDGET_WINDOWS: Final[int] = 300
"""The budget while paused (opening a recording, stepping, seeking): the frame shown and a few
ahead, so the map and its arrows come at once; pressing play sends a stretch with the full budget."""
MAX_LOOP_FRAMES: Final[int] = 900
"""A Review loop holds every frame of tracks up to this long (36 s at 25 Hz), every n-th beyond."""
REVIEW_LOOP_S: Final[float] = 6.0
REVIEW_SPEEDS: Final[tuple[float, ...]] = (0.5, 1.0, 2.0, 4.0)
ROW_COLUMNS: Final[dict[str, str]] = {
    "track": "int32", "x": "float64", "y": "float64", "heading": "float32", "length": "float32", "width": "float32",
    "speed": "float32", "type": "int16", "road": "int16", "excluded": "int8", "turn": "int8", "confidence": "float32",
}  # fmt: skip
"""A stretch's per-row columns and the types they travel in: one Arrow table of typed columns, which
the browser reads as typed arrays (``player.js``'s ROW_COLUMNS), not JSON lists of numbers. Positions
stay float64: a recording in map or UTM coordinates (hundreds of km) would lose centimetres in
float32. No int64: JavaScript would get BigInts."""


@dataclass(frozen=True)
class PlayerEvent:
    """What the browser reported since the last run: ``position`` (frame, playing, speed and a
    sequence number) and ``click`` (a track and the frame it was clicked at, or None)."""

    frame: int | None
    playing: bool | None
    speed: float | None
    seq: int | None
    clicked_track: int | None
    clicked_frame: int | None
    reason: str | None = None
    """Why the position came (``player.js``'s ``report``): ``"shown"`` (the first map is drawn,
    with ``report_shown``), ``"play"``, ``"pause"``, ``"step"``, ``"seek"``, ``"speed"``, ``"end"``
    or ``"refill"`` (the next stretch)."""


def window_stride(speed: float) -> int:
    """Every n-th frame a stretch holds: all at x1 and below, every 2nd at x2 and so on, so a
    stretch has about the same number of frames (and bytes) at every speed."""
    return max(1, math.floor(speed))


def window_frames(frame: int, speed: float, frame_rate_hz: float, num_frames: int, *, loop: tuple[int, int] | None = None) -> np.ndarray:
    """The frames of the stretch around ``frame``: from MAX_TRAIL_S back (for the trails) to
    WINDOW_AHEAD_S ahead at ``speed``, every :func:`window_stride` frames, aligned to the stride so
    that consecutive stretches share frames. ``loop`` (first, last): the whole loop instead."""
    if loop is not None:
        first, last = loop
        stride = max(1, (last - first) // MAX_LOOP_FRAMES)
        return np.unique(np.append(np.arange(first, last + 1, stride), last)).astype(np.int64)
    stride = window_stride(speed)
    back = int(MAX_TRAIL_S * frame_rate_hz)
    ahead = int(WINDOW_AHEAD_S * frame_rate_hz * max(speed, 1.0))
    first = max(0, (frame - back) // stride * stride)
    last = min(num_frames - 1, frame + ahead)
    frames = np.arange(first, last + 1, stride, dtype=np.int64)
    # The current frame is always in, so a pause at any frame shows exactly that frame.
    return np.unique(np.append(frames, [min(max(frame, 0), num_frames - 1)]))


def review_loop_speed(first: int, last: int, frame_rate_hz: float) -> float:
    """The speed (one of REVIEW_SPEEDS, x1 at least) at which a track's loop takes about REVIEW_LOOP_S."""
    wanted = (last - first + 1) / (frame_rate_hz * REVIEW_LOOP_S)
    return float(max((speed for speed in REVIEW_SPEEDS if speed <= max(wanted, 1.0)), default=1.0))


def _rounded(values: np.ndarray, decimals: int) -> list[float]:
    return np.round(np.asarray(values, dtype=float), decimals).tolist()


def pack_window(
    scene: PlaybackScene,
    frames: np.ndarray,
    *,
    shown_classes: list[str] | None = None,
    show_excluded: bool = True,
    predictions: FramePredictions | None = None,
    prediction_every: int = 1,
    exact_frame: int | None = None,
    prediction_budget: int = PREDICTION_BUDGET_WINDOWS,
) -> dict[str, Any]:
    """The agents of ``frames`` (ascending) as columns for the browser.

    With ``prediction_every`` n > 1 the model runs on every n-th frame only (and on
    ``exact_frame``), and each row shows the prediction of its track at the last such frame: an
    ensemble on 60 vehicles costs about 0.4 ms a window on one core, so predicting every frame at
    x1 would take most of a core from the browser, for arrows that change little in 0.2 s. At most
    ``prediction_budget`` vehicle windows are run: the frame shown first, then the frames ahead,
    then those behind it, nearest first; a row past the last predicted frame holds that frame's
    prediction, a row before the first has none.

    Returns ``frames`` (F,), ``offsets`` (F + 1,: the rows of frame i are offsets[i]:offsets[i+1]),
    ``types`` and ``roads`` (names) as lists, and per row (R,) a numpy array of the type
    :data:`ROW_COLUMNS` gives: ``track``, ``x``, ``y`` (m), ``heading`` (deg), ``length``,
    ``width`` (m), ``speed`` (m/s), ``type`` (index into ``types``), ``road`` (index into
    ``roads``), ``excluded`` (0/1), ``turn`` (index into the maneuvers, -1 without a prediction)
    and ``confidence``. Rows within a frame are ordered by track id.
    """
    frames = np.asarray(frames, dtype=np.int64)
    pieces = [scene.agents_at(int(frame)) for frame in frames]
    keep_masks = []
    for agents in pieces:
        keep = np.ones(len(agents), dtype=bool) if shown_classes is None else np.isin(agents.agent_class, shown_classes)
        if not show_excluded:
            keep &= agents.excluded == EXCLUDED_NONE
        keep_masks.append(keep)
    pieces = [agents.subset(keep) for agents, keep in zip(pieces, keep_masks, strict=True)]
    counts = np.array([len(agents) for agents in pieces], dtype=np.int64)
    row_frames = np.repeat(frames, counts)

    def column(name: str) -> np.ndarray:
        return np.concatenate([getattr(agents, name) for agents in pieces]) if pieces else np.zeros(0)

    track = column("track_id").astype(np.int64)
    order = np.lexsort((track, row_frames))  # by frame, then track id
    track, row_frames = track[order], row_frames[order]
    agent_type = column("agent_type").astype(str)[order]
    road = column("road").astype(str)[order]
    types, type_index = np.unique(agent_type, return_inverse=True) if len(agent_type) else (np.zeros(0, dtype=str), np.zeros(0, dtype=int))
    roads, road_index = np.unique(road, return_inverse=True) if len(road) else (np.zeros(0, dtype=str), np.zeros(0, dtype=int))
    turn = np.full(len(track), NO_PREDICTION, dtype=np.int64)
    confidence = np.zeros(len(track))
    if predictions is not None and len(track):
        every = max(1, int(prediction_every))
        asked = np.unique(frames - frames % every)
        if exact_frame is not None:
            asked = np.unique(np.append(asked, int(exact_frame)))
        asked = asked[(asked >= 0) & (asked < scene.num_frames)]
        asked = _within_budget(asked, frames, counts, exact_frame, prediction_budget)
        predicted_frames, predicted_tracks, probabilities = predictions.window(asked)
        # Each row takes its own frame's prediction where there is one, else the last one before.
        before = np.searchsorted(asked, row_frames, side="right") - 1
        source_frames = np.where(before >= 0, asked[np.maximum(before, 0)], -1)
        if len(predicted_frames):
            # Rows and predictions are both sorted by (frame, track): match them by one search.
            keys = source_frames * (1 << 32) + track
            predicted_keys = predicted_frames * (1 << 32) + predicted_tracks
            sort = np.argsort(predicted_keys, kind="stable")
            found = np.searchsorted(predicted_keys[sort], keys)
            found = np.minimum(found, len(sort) - 1)
            matched = predicted_keys[sort][found] == keys
            matched_probabilities = probabilities[sort][found[matched]]
            turn[matched] = matched_probabilities.argmax(axis=1)
            confidence[matched] = matched_probabilities.max(axis=1)
    rows = {
        "track": track,
        "x": column("x_m")[order],
        "y": column("y_m")[order],
        "heading": column("heading_deg")[order],
        "length": column("length_m")[order],
        "width": column("width_m")[order],
        "speed": column("speed_mps")[order],
        "type": np.asarray(type_index),
        "road": np.asarray(road_index),
        "excluded": column("excluded").astype(str)[order] != "",
        "turn": turn,
        "confidence": confidence,
    }
    return {
        "frames": frames.tolist(),
        "offsets": np.concatenate([[0], np.cumsum(counts)]).tolist(),
        "types": [str(name) for name in types],
        "roads": [str(name) for name in roads],
        **{name: np.asarray(rows[name]).astype(dtype, copy=False) for name, dtype in ROW_COLUMNS.items()},
    }


def _within_budget(asked: np.ndarray, frames: np.ndarray, counts: np.ndarray, exact_frame: int | None, budget: int) -> np.ndarray:
    """The frames of ``asked`` (ascending) to predict, their vehicles (at most the rows of each frame,
    ``counts`` per frame of ``frames``) within ``budget``: the shown frame, then ahead, then behind.
    A grid frame between two frames of a fast stretch counts as many vehicles as the next one."""
    if not len(asked):
        return asked
    per_frame = counts[np.minimum(np.searchsorted(frames, asked), len(frames) - 1)]
    anchor = int(exact_frame) if exact_frame is not None else int(asked[0])
    ahead = asked >= anchor
    # Priority: the anchor, then ascending ahead of it, then descending behind it.
    priority = np.where(ahead, asked - anchor, (asked.max() - anchor + 1) + (anchor - asked))
    order = np.argsort(priority, kind="stable")
    within = np.cumsum(per_frame[order]) <= max(budget, int(per_frame[order][0]))
    return np.sort(asked[order][within])


def pack_timeline(
    timeline: pd.DataFrame | None, *, track_id: int, event_frame: int | None, last_counted_frame: int | None, truth: str | None
) -> dict[str, Any]:
    """The selected track's probability timeline for the strip under the map."""
    if timeline is None or not len(timeline):
        return {"track": track_id, "frames": [], "p": [], "event": event_frame, "lastCounted": last_counted_frame, "truth": truth}
    return {
        "track": track_id,
        "frames": timeline["frame"].astype(int).tolist(),
        "p": [_rounded(timeline[column].to_numpy(), 3) for column in PROBABILITY_COLUMNS],
        "event": event_frame,
        "lastCounted": last_counted_frame,
        "truth": truth,
    }


def style() -> dict[str, Any]:
    """Colours and the arrow rule, the same as the Plotly map's (``ui.map_style``)."""
    return {
        "agentColours": {str(name): colour for name, colour in AGENT_COLOURS.items()},
        "otherColour": OTHER_AGENT_COLOUR,
        "maneuvers": list(MANEUVER_CLASSES),
        "intentionColours": [INTENTION_COLOURS[name] for name in MANEUVER_CLASSES],
        "turnDeg": [INTENTION_TURN_DEG[name] for name in MANEUVER_CLASSES],
        "arrowMinM": ARROW_MIN_LENGTH_M,
        "arrowPerConfidenceM": ARROW_LENGTH_PER_CONFIDENCE_M,
    }


@cache
def _component() -> Any:
    import streamlit as st

    return st.components.v2.component(
        "intent_studio.player",
        html=(PLAYER_DIR / "player.html").read_text(encoding="utf-8"),
        css=(PLAYER_DIR / "player.css").read_text(encoding="utf-8"),
        js=(PLAYER_DIR / "player.js").read_text(encoding="utf-8"),
        isolate_styles=False,
    )


def read_event(value: Any) -> PlayerEvent:
    """What the player's state in ``st.session_state[key]`` says (a mapping with ``position`` and
    ``click``; anything else reads as no event)."""
    getter = getattr(value, "get", None)
    position = (getter("position") if getter else None) or {}
    click = (getter("click") if getter else None) or {}
    if not isinstance(position, dict):
        position = {}
    if not isinstance(click, dict):
        click = {}
    return PlayerEvent(
        frame=int(position["frame"]) if position.get("frame") is not None else None,
        playing=bool(position["playing"]) if position.get("playing") is not None else None,
        speed=float(position["speed"]) if position.get("speed") is not None else None,
        seq=int(position["seq"]) if position.get("seq") is not None else None,
        clicked_track=int(click["track"]) if click.get("track") is not None else None,
        clicked_frame=int(click["frame"]) if click.get("frame") is not None else None,
        reason=str(position["reason"]) if position.get("reason") is not None else None,
    )


@dataclass(frozen=True)
class PlayerStart:
    """Where the browser starts: a new ``token`` makes it take this frame, play state and speed
    even while it plays (a jump); the same token leaves it where it is."""

    token: int
    frame: int
    playing: bool
    speed: float


@dataclass(frozen=True)
class PlayerSpec:
    """Everything ``player.js`` reads, typed: Playback and Review each fill one in
    (:meth:`data` turns it into the component's JSON)."""

    player_id: str
    """Which recording (and track) is shown: a new id is a new scene for the browser."""
    extent_m: tuple[float, float, float, float]
    """x0, x1, y0, y1 of the map in metres."""
    background: str | None
    """The background image as a data URI, or None (a plain canvas)."""
    background_key: str
    """The image is sent again only when this changes."""
    frame_rate_hz: float
    num_frames: int
    window: dict[str, Any]
    """The stretch of frames (:func:`pack_window`)."""
    trail_frames: int
    show_ids: bool
    selected: int | None
    start: PlayerStart
    keys: str
    """Which keyboard map: ``"playback"`` (arrows step) or ``"review"`` (the decision keys)."""
    speeds: tuple[float, ...]
    max_height_share: float
    """The map is at most this share of the window's height."""
    timeline: dict[str, Any] | None = None
    """The selected track's intention strip (:func:`pack_timeline`)."""
    loop: tuple[int, int] | None = None
    """First and last frame played over and over (Review's track loop)."""
    show_strip: bool = True
    report_shown: bool = False
    """The browser reports its first map (a position with reason ``"shown"``): the page waits for
    it before starting work that would make the map later."""

    def data(self) -> dict[str, Any]:
        """The component's data, in ``player.js``'s names: JSON, except ``rows`` (the stretch's
        per-row columns, :data:`ROW_COLUMNS`), a DataFrame that Streamlit sends as Arrow."""
        return {
            "id": self.player_id, "extent": list(self.extent_m), "background": self.background,
            "backgroundKey": self.background_key, "frameRate": self.frame_rate_hz, "numFrames": self.num_frames,
            "window": {name: value for name, value in self.window.items() if name not in ROW_COLUMNS},
            "rows": stretch_rows(self.window), "style": style(), "trailFrames": self.trail_frames, "showIds": self.show_ids,
            "selected": self.selected, "timeline": self.timeline, "showStrip": self.show_strip,
            "start": {"token": self.start.token, "frame": self.start.frame, "playing": self.start.playing, "speed": self.start.speed},
            "loop": list(self.loop) if self.loop is not None else None, "keys": self.keys, "speeds": list(self.speeds),
            "maxHeightShare": self.max_height_share, "reportShown": self.report_shown,
        }  # fmt: skip


def stretch_rows(window: dict[str, Any]) -> pd.DataFrame:
    """The per-row columns of a stretch (:func:`pack_window`) as one table of :data:`ROW_COLUMNS`'
    types; a stretch without them (no frames) gives an empty table of the same columns."""
    return pd.DataFrame({name: np.asarray(window.get(name, ()), dtype=dtype) for name, dtype in ROW_COLUMNS.items()})


def player(key: str, spec: PlayerSpec, *, on_position: Callable[[], None], on_click: Callable[[], None]) -> None:
    """Mount the player with ``spec``. Its reports arrive through the callbacks, before the run
    they cause, with :func:`read_event` of ``st.session_state[key]``."""
    _component()(key=key, data=spec.data(), on_position_change=on_position, on_click_change=on_click, height="content")
