"""Playback: a recording over its map, with road labels and live intention probabilities.

The options, the model and the controls are ``*_ui`` functions; the map is a fragment that reruns
on its own while playing.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import streamlit as st

from intent_core.data import Recording
from intent_core.errors import IntentError
from intent_core.experiments import model_data_notes
from intent_core.labelling import LabelResult
from intent_core.model.inference import PROBABILITY_COLUMNS, FramePredictions
from intent_core.roadmap import roadmap_filename
from ui import context, state
from ui.figures import background_data_uri, map_figure, probability_timeline_figure, track_series_figure
from ui.keyboard import keyboard_shortcuts
from ui.navigation import ensure_app_navigation
from ui.playback_state import SPEEDS, TICK_S, PlaybackState, advance, format_time, jump_to_time, step, toggle_play, unanchored
from ui.raster import MapRenderer, timeline_strip
from ui.selection import clicked_track


@dataclass(frozen=True)
class MapOptions:
    """What the options above the map choose: they change what is drawn, not the position."""

    shown_classes: list[str]
    model_choice: str
    trail_s: float
    show_excluded: bool
    show_ids: bool


def road_labels_ui(ctx: context.StudioContext, recording: Recording) -> tuple[LabelResult | None, Path | None]:
    """The recording's road labels (None without a roadmap, with the reason shown)."""
    roadmap_path = ctx.roadmap_path(recording.location_id)
    if roadmap_path is None:
        st.warning(
            f"No roadmap for location {recording.location_id} ({roadmap_filename(recording.location_id)}): "
            "the recording plays without road labels, exclusions or predictions. Draw one on the Roads page."
        )
        return None, None
    try:
        return context.labels_cached(ctx.source, recording, roadmap_path), roadmap_path
    except IntentError as error:
        st.error(f"Road labels are off: {error}")
        return None, roadmap_path


def options_ui(recording: Recording, models: list[Path], has_labels: bool) -> MapOptions:
    """Classes, model, trails and toggles above the map."""
    columns = st.columns([2, 2, 1.2, 1.2, 1.2])
    classes_present = sorted(recording.tracks_meta["class"].astype(str).unique())
    return MapOptions(
        shown_classes=columns[0].multiselect("Classes", classes_present, default=classes_present, key="pb_classes"),
        model_choice=columns[1].selectbox(
            "Intention model",
            ["none", *[str(path) for path in models]],
            index=1 if models and has_labels else 0,
            format_func=lambda value: "no predictions" if value == "none" else Path(value).name,
            key="pb_model",
        ),
        trail_s=columns[2].slider("Trails (s)", 0.0, 5.0, 2.0, 0.5, key="pb_trails"),
        show_excluded=columns[3].toggle("Show excluded", value=True, key="pb_excluded"),
        show_ids=columns[4].toggle("Track ids", value=True, key="pb_ids"),
    )


def predictions_ui(
    ctx: context.StudioContext, recording: Recording, labels: LabelResult | None, models: list[Path], choice: str
) -> FramePredictions | None:
    """The chosen model's per-frame predictions, with its notes; None without a usable one."""
    if choice == "none":
        if not models:
            st.caption(
                "No model found in data/models or the workspace: train one on the Models page or with `python -m intent_core train`."
            )
        return None
    if labels is None:
        st.info("Predictions need the location's roadmap (to know which vehicles are eligible).")
        return None
    try:
        model_dir = next(path for path in models if str(path) == choice)
        model = context.load_model_cached(model_dir)
        predictor = context.predictor_cached(model, model_dir, recording, labels)
    except (IntentError, StopIteration) as error:
        st.error(f"The model cannot be used: {error or 'it is gone from its folder'}")
        return None
    for note in model_data_notes(model, ctx.data_dir, [recording]) + predictor.notes:
        st.caption(f"⚠ {note}")
    return context.frame_predictions(predictor, model_dir, recording)


ensure_app_navigation()
st.title("Playback")
ctx, recording = context.page_recording("No recording to play in `{data_dir}`. Choose a folder of recordings in the sidebar.")
labels, roadmap_path = road_labels_ui(ctx, recording)
scene = context.scene_cached(recording, labels, roadmap_path)
models = ctx.workspace.model_dirs()
options = options_ui(recording, models, labels is not None)
shown_classes, trail_s, show_excluded, show_ids = options.shown_classes, options.trail_s, options.show_excluded, options.show_ids
predictions_cache = predictions_ui(ctx, recording, labels, models, options.model_choice)
predictor = predictions_cache.predictor if predictions_cache is not None else None
source = ctx.source
background = background_data_uri(recording) if recording.background_path else None
renderer = MapRenderer(recording)
frame_rate = recording.meta.frame_rate_hz
num_frames = recording.num_frames
track_labels = labels.labels.set_index("trackId") if labels is not None else None


def _set_state(new_state: PlaybackState) -> None:
    state.set_playback_state(source, new_state)


def _on_speed() -> None:
    if st.session_state["pb_speed"] is not None:
        _set_state(unanchored(state.playback_state(source), speed=float(st.session_state["pb_speed"])))


def _toggle() -> None:
    _set_state(toggle_play(state.playback_state(source), num_frames))


def _step(frames: int) -> None:
    _set_state(step(state.playback_state(source), frames, num_frames))


def _jump() -> None:
    if st.session_state["pb_jump"] is not None:
        _set_state(jump_to_time(state.playback_state(source), st.session_state["pb_jump"], frame_rate, num_frames))


def _drag() -> None:
    _set_state(unanchored(state.playback_state(source), frame=int(st.session_state["pb_frame"])))


# The controls sit outside the map fragment: while playing, the fragment holds only what changes
# (progress, frame, caption), because every element it re-creates costs the browser time.
state_now = state.playback_state(source)
controls = st.columns([0.6, 0.6, 0.6, 0.6, 2.3, 1.3])
for column, frames, label in zip(controls[0:4], (-25, -1, 1, 25), ("−25", "−1", "+1", "+25"), strict=True):
    column.button(label, key=f"pb_step_{frames}", width="stretch", help=f"{frames:+d} frames", on_click=_step, args=(frames,))
st.session_state.setdefault("pb_speed", state_now.speed)
controls[4].segmented_control(
    "Speed", SPEEDS, key="pb_speed", format_func=lambda s: f"×{s:g}", on_change=_on_speed, label_visibility="collapsed"
)
controls[5].number_input(
    "Jump to (s)",
    0.0,
    num_frames / frame_rate,
    value=None,
    step=1.0,
    key="pb_jump",
    placeholder="jump to s",
    label_visibility="collapsed",
    on_change=_jump,
)
if not state_now.playing:
    st.session_state["pb_frame"] = state_now.frame
    st.slider("Frame", 0, max(num_frames - 1, 0), key="pb_frame", label_visibility="collapsed", on_change=_drag)
playing = state_now.playing


@st.fragment(run_every=TICK_S if playing else None)
def player() -> None:
    started = time.perf_counter()
    st.session_state["pb_updates"] = st.session_state.get("pb_updates", 0) + 1
    current = advance(state.playback_state(source), time.monotonic(), frame_rate, num_frames)
    _set_state(current)
    if current.playing != playing:  # reached the end: stop the timer, bring the controls back
        st.rerun()
    # Play/Pause lives inside the fragment: a click outside it can race with the timer's fragment
    # reruns and be lost, while a click here is handled by the next fragment run.
    if st.button("Pause" if current.playing else "Play", key="pb_play", type="primary", on_click=_toggle):
        st.rerun()
    if current.playing:
        st.progress(current.frame / max(num_frames - 1, 1))

    agents = scene.agents_at(current.frame)
    keep = np.isin(agents.agent_class, shown_classes)
    if not show_excluded:
        keep &= agents.excluded == ""
    agents = agents.subset(keep)
    trails = scene.trails(current.frame, int(trail_s * frame_rate), agents.track_id) if trail_s > 0 else None
    predictions = predictions_cache.at(current.frame) if predictions_cache is not None else None
    selected = st.session_state.get(state.SELECTED_TRACK)
    if current.playing:
        # While playing, stream server-drawn frames: the browser swaps images far faster than it
        # redraws an interactive chart. Pausing brings the interactive map back.
        st.image(
            renderer.render(agents, trails=trails, predictions=predictions, selected_track=selected, show_ids=show_ids), width="stretch"
        )
    else:
        figure = map_figure(
            recording, agents, background=background, trails=trails, predictions=predictions, selected_track=selected, show_ids=show_ids
        )
        event = st.plotly_chart(
            figure, key="pb_map", on_select="rerun", selection_mode="points", config={"displaylogo": False, "scrollZoom": True}
        )
        clicked = clicked_track(event)
        if clicked is not None and clicked != selected:
            st.session_state[state.SELECTED_TRACK] = clicked
    server_ms = (time.perf_counter() - started) * 1000
    st.caption(
        f"frame {current.frame} / {num_frames - 1} · {format_time(current.frame, frame_rate)} · {len(agents)} agents · "
        f"{'playing' if current.playing else 'paused'} ×{current.speed:g} · update {st.session_state['pb_updates']} · server {server_ms:.0f} ms",
        help="Updates count the map redraws of this session; server time is what the last one took to compute.",
    )
    track_details(current.frame, current.playing)


def _on_pick() -> None:
    st.session_state[state.SELECTED_TRACK] = st.session_state["pb_track_picker"]


def track_details(frame: int, playing: bool) -> None:
    """Time series of the selected track, below the map."""
    tracks = recording.tracks
    ids = [int(t) for t in recording.tracks_meta["trackId"]]
    selected = st.session_state.get(state.SELECTED_TRACK)
    if selected not in ids:
        selected = None
    if not playing:
        st.session_state["pb_track_picker"] = selected
        st.selectbox(
            "Selected track (or click a vehicle on the map)",
            [None, *ids],
            key="pb_track_picker",
            format_func=lambda t: "none" if t is None else f"track {t}",
            on_change=_on_pick,
        )
    if selected is None:
        return
    rows = tracks[tracks["trackId"] == selected]
    series = pd.DataFrame(
        {
            "frame": rows["frame"].to_numpy(),
            "speed": np.hypot(rows["xVelocity"], rows["yVelocity"]).to_numpy(),
            "heading": rows["heading"].to_numpy(),
            "road": scene.road_of_rows(rows.index.to_numpy()),
        }
    )
    event_frame = truth = None
    if track_labels is not None and selected in track_labels.index:
        row = track_labels.loc[selected]
        event_frame = None if pd.isna(row["eventFrame"]) else int(row["eventFrame"])
        truth = row["maneuver"] or None
        st.markdown(
            f"**Track {selected}** · {row['class']} · entry `{row['entryRoad'] or '–'}` → exit `{row['exitRoad'] or '–'}` · "
            f"maneuver **{row['maneuver'] or '–'}**{' · excluded: ' + row['excluded'] if row['excluded'] else ''}"
            f"{f' · event at frame {event_frame}' if event_frame is not None else ''}"
        )
    has_timeline = predictor is not None and selected in set(predictor.track_ids.tolist())
    timeline = predictions_cache.timeline(selected, stride_frames=5) if has_timeline else None
    if playing:
        st.image(
            timeline_strip(
                series["frame"].to_numpy(),
                {"speed": series["speed"].to_numpy(), "heading": series["heading"].to_numpy()},
                frame=frame,
                event_frame=event_frame,
            ),
            caption="speed (grey) and heading (purple); red: event, black: now",
        )
        if timeline is not None:
            probabilities = {column: timeline[column].to_numpy() for column in PROBABILITY_COLUMNS}
            st.image(
                timeline_strip(timeline["frame"].to_numpy(), probabilities, frame=frame, event_frame=event_frame),
                caption=f"p(straight) blue, p(left) pink, p(right) yellow; labelled maneuver: {truth or '–'}",
            )
        return
    left, right = st.columns(2)
    left.plotly_chart(track_series_figure(series, frame=frame, event_frame=event_frame, frame_rate_hz=frame_rate), key="pb_series")
    if timeline is not None:
        right.plotly_chart(
            probability_timeline_figure(timeline, frame=frame, event_frame=event_frame, truth=truth, frame_rate_hz=frame_rate),
            key="pb_timeline",
        )
        current = timeline.iloc[int(np.argmin(np.abs(timeline["frame"].to_numpy() - frame)))]
        right.caption(" · ".join(f"{column[2:]} {current[column]:.0%}" for column in PROBABILITY_COLUMNS))
    elif predictor is not None:
        right.info("This track is excluded from prediction (pedestrian, bicycle or parked).")


keyboard_shortcuts(
    {
        "Space": ["Play", "Pause"],
        "ArrowLeft": ["−1"],
        "ArrowRight": ["+1"],
        "Shift+ArrowLeft": ["−25"],
        "Shift+ArrowRight": ["+25"],
    }
)
st.caption("Keys: space play/pause · ← → one frame · shift+← → 25 frames · click a vehicle to follow it")
player()
