"""Playback: a recording over its map, with road labels and live intention probabilities.

The options, the model and the track details are ``*_ui`` functions. The map is the browser
player (``ui.player``): the browser animates a stretch of frames and reports play, pause, steps,
seeks and clicks; the fragment around it reruns only then, or to send the next stretch.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Final

import numpy as np
import pandas as pd
import streamlit as st

from intent_core.data import Recording
from intent_core.errors import IntentError
from intent_core.labelling import LabelResult
from intent_core.model.features import PROBABILITY_COLUMNS
from intent_core.roadmap import roadmap_filename
from intent_core.threads import warm_torch_in_background
from ui import context, state
from ui.figures import probability_timeline_figure, track_series_figure
from ui.map_style import arrow_legend_html
from ui.navigation import ensure_app_navigation, hold_torch_warm_up
from ui.playback_state import SPEEDS, PlaybackState, jump_to_time
from ui.player import (
    MAX_TRAIL_S,
    PAUSED_PREDICTION_BUDGET_WINDOWS,
    PREDICTION_BUDGET_WINDOWS,
    PREDICTION_EVERY_FRAMES,
    PlayerSpec,
    PlayerStart,
    pack_timeline,
    pack_window,
    player,
    read_event,
    window_frames,
    window_stride,
)
from ui.state import escape_markdown

if TYPE_CHECKING:  # the model (and torch) load only when predictions are shown
    from intent_core.model.inference import FramePredictions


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
        return context.labels_cached(ctx.source, recording, roadmap_path, ctx.workspace), roadmap_path
    except IntentError as error:
        st.error(f"Road labels are off: {escape_markdown(error)}")
        return None, roadmap_path


def options_ui(recording: Recording, models: list[Path], has_labels: bool, on_jump: Callable[[], None]) -> MapOptions:
    """Classes, model, trails and toggles above the map, and the jump-to-second box beside them
    (one row, to leave the map room)."""
    # The toggles get room for their whole labels (at 1366 px "Excluded" read "E…").
    columns = st.columns([2.3, 1.6, 1.1, 1.25, 0.85, 0.9])
    columns[5].number_input(
        "Jump to (s)",
        0.0,
        recording.num_frames / recording.meta.frame_rate_hz,
        value=None,
        step=1.0,
        key="pb_jump",
        placeholder="second…",
        on_change=on_jump,
    )
    classes_present = sorted(recording.tracks_meta["class"].astype(str).unique())
    return MapOptions(
        shown_classes=columns[0].pills(
            "Classes", classes_present, selection_mode="multi", default=classes_present, key="pb_classes", wrap=True
        ),
        model_choice=columns[1].selectbox(
            "Intention model",
            ["none", *[str(path) for path in models]],
            # A model another page asked for (Review's "Open in Playback") is already in the state,
            # and wins; a default beside it would only draw Streamlit's warning.
            index=1 if models and has_labels and state.PLAYBACK_MODEL not in st.session_state else 0,
            format_func=lambda value: "no predictions" if value == "none" else Path(value).name,
            key=state.PLAYBACK_MODEL,
        ),
        trail_s=columns[2].slider("Trails (s)", 0.0, MAX_TRAIL_S, 2.0, 0.5, key="pb_trails"),
        show_excluded=columns[3].toggle(
            "Excluded", value=True, key="pb_excluded", help="Show the agents the labelling excludes (pedestrians, bicycles, parked cars)"
        ),
        show_ids=columns[4].toggle("Ids", value=True, key="pb_ids", help="Track ids over the agents"),
    )


@dataclass
class ModelOutcome:
    """What the chosen model gives the page: its per-frame predictions, or a model still to load
    (the page starts its load once the map is drawn), and what to say about it under the map
    (said there, what comes with the model never moves the map down)."""

    predictions: FramePredictions | None = None
    to_load: Path | None = None
    notes: list[str] = field(default_factory=list)
    error: str | None = None


def predictions_ui(
    ctx: context.StudioContext, recording: Recording, labels: LabelResult | None, roadmap_path: Path | None, models: list[Path], choice: str
) -> ModelOutcome:
    """The chosen model's per-frame predictions and notes; no predictions without a usable one."""
    if choice == "none":
        if not models:
            st.caption(
                "No model found in data/models or the workspace: train one on the Models page or with `python -m intent_core train`."
            )
        return ModelOutcome()
    if labels is None:
        st.info("Predictions need the location's roadmap (which vehicles are eligible, where each one is in the junction): no arrows.")
        return ModelOutcome()
    try:
        model_dir = next(path for path in models if str(path) == choice)
        loading = context.model_load_begun(model_dir)
        if loading is None or not loading.done():
            return ModelOutcome(to_load=model_dir)  # the map and its agents first; the arrows follow (#31)
        model = loading.result()
        predictor = context.predictor_cached(model, model_dir, ctx.source, recording, labels, roadmap_path)
    except (IntentError, StopIteration) as error:
        return ModelOutcome(error=f"The model cannot be used: {escape_markdown(error or 'it is gone from its folder')}")
    from intent_core.experiments import model_data_notes

    return ModelOutcome(
        predictions=context.frame_predictions(predictor, model_dir, ctx.source, labels, roadmap_path),
        notes=[f"⚠ {escape_markdown(note)}" for note in model_data_notes(model, ctx.data_dir, [recording]) + predictor.notes],
    )


def track_details_ui(
    recording: Recording,
    reviewed: pd.DataFrame | None,
    predictions_cache: FramePredictions | None,
    frame: int | None,
) -> None:
    """The selected track below the map: its roads and label, speed and heading over time, and its
    intention probabilities with the event, the last scored window end and ``frame`` marked.
    ``frame`` None (playing): the label line only. Two charts redrawn with every stretch kept the
    browser from drawing a clicked vehicle's strip for seconds on a busy machine."""
    tracks = recording.tracks
    ids = [int(t) for t in recording.tracks_meta["trackId"]]
    selected = st.session_state.get(state.SELECTED_TRACK)
    if selected not in ids:
        selected = None
    # The picker belongs to the selection it shows: a click on the map makes a new one. Kept under
    # one key, a stretch request sent before the browser had the clicked track would carry the
    # picker's old value and undo the click.
    choices = [None, *ids]
    st.selectbox(
        "Selected track (or click a vehicle on the map)",
        choices,
        index=choices.index(selected),
        key=track_picker_key(selected),
        format_func=lambda t: "none" if t is None else f"track {t}",
        on_change=_on_pick,
        args=(track_picker_key(selected),),
    )
    if selected is None:
        return
    event_frame, truth = _label_of(reviewed, selected)
    if reviewed is not None and selected in set(reviewed["trackId"]):
        row = reviewed.set_index("trackId").loc[selected]
        # Which truth this is: an annotator's decision from the label store, or the pipeline's.
        source = f"reviewed by {escape_markdown(row['annotator'])} ({row['status']})" if row["status"] != "auto" else "automatic"
        st.markdown(
            f"**Track {selected}** · {row['class']} · entry `{row['entryRoad'] or '–'}` → exit `{row['exitRoad'] or '–'}` · "
            f"maneuver **{row['maneuver'] or '–'}** · {source}{' · excluded: ' + row['excluded'] if row['excluded'] else ''}"
            f"{f' · event at frame {event_frame}' if event_frame is not None else ''}"
        )
    else:
        st.markdown(f"**Track {selected}**")
    if frame is None:
        st.caption(
            "Playing: the strip under the map shows this track's intention timeline as it goes. "
            "Pause (space) for its speed, heading and probability charts."
        )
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
    left, right = st.columns(2)
    left.plotly_chart(track_series_figure(series, frame=frame, event_frame=event_frame, frame_rate_hz=frame_rate), key="pb_series")
    timeline = _timeline_of(predictions_cache, selected)
    if timeline is not None:
        right.plotly_chart(
            probability_timeline_figure(
                timeline,
                frame=frame,
                event_frame=event_frame,
                truth=truth,
                frame_rate_hz=frame_rate,
                last_counted_frame=_last_counted(predictions_cache, event_frame),
            ),
            key="pb_timeline",
        )
        current = timeline.iloc[int(np.argmin(np.abs(timeline["frame"].to_numpy() - frame)))]
        right.caption(" · ".join(f"{column[2:]} {current[column]:.0%}" for column in PROBABILITY_COLUMNS))
    elif predictions_cache is not None:
        right.info("This track is excluded from prediction (pedestrian, bicycle or parked).")


def _label_of(labels: pd.DataFrame | None, track_id: int) -> tuple[int | None, str | None]:
    """The track's event frame and labelled maneuver, reviewed first (None where it has none)."""
    if labels is None:
        return None, None
    table = labels.set_index("trackId")
    if track_id not in table.index:
        return None, None
    row = table.loc[track_id]
    return (None if pd.isna(row["eventFrame"]) else int(row["eventFrame"])), (row["maneuver"] or None)


def _timeline_of(predictions_cache: FramePredictions | None, track_id: int) -> pd.DataFrame | None:
    if predictions_cache is None or track_id not in set(predictions_cache.predictor.track_ids.tolist()):
        return None
    return predictions_cache.timeline(track_id, stride_frames=5)


def _last_counted(predictions_cache: FramePredictions | None, event_frame: int | None) -> int | None:
    """The last window end that evaluation scores: the model's horizon before the event."""
    if predictions_cache is None or event_frame is None:
        return None
    return event_frame - predictions_cache.predictor.model.window.horizon_frames(frame_rate)


ensure_app_navigation()
st.title("Playback")
ctx, recording = context.page_recording("No recording to play in `{data_dir}`. Choose a folder of recordings in the sidebar.")
labels, roadmap_path = road_labels_ui(ctx, recording)
reviewed = context.reviewed_labels(ctx.workspace, labels) if labels is not None else None
scene = context.scene_cached(ctx.source, recording, labels, roadmap_path)
models = ctx.workspace.model_dirs()
context.watch_models(ctx.workspace, models)
source = ctx.source
frame_rate = recording.meta.frame_rate_hz
num_frames = recording.num_frames
START_TOKEN_KEY = "pb_start_token"
TRACK_PICKER_KEY = "pb_track_picker"
MAP_SHOWN_KEY = "pb_map_shown"  # session state: the browser has drawn this session's first map (its "shown" report)
HELD_MODEL_KEY = "pb_held_model"  # session state: the model folder whose load waits for the first map
RUN_PAGE_KEY = "pb_run_page"  # session state: the player's report began the model's load; the whole page runs to wait for it
if not st.session_state.get(MAP_SHOWN_KEY):
    # Until the first map is on screen, the model's load and torch's imports wait (#31).
    hold_torch_warm_up()

if state.playback_state_key(source) not in st.session_state:
    # A fresh session (a link, a reload): the address says what to show, paused there.
    wanted = state.playback_from_url(
        st.query_params, num_frames, {int(t) for t in recording.tracks_meta["trackId"]}, {path.name: str(path) for path in models}
    )
    if "frame" in wanted:
        state.set_playback_state(source, PlaybackState(frame=wanted["frame"]))
    if "track" in wanted:
        st.session_state[state.SELECTED_TRACK] = wanted["track"]
    if "model" in wanted:
        st.session_state[state.PLAYBACK_MODEL] = wanted["model"]


def _map_shown() -> None:
    """The browser has drawn its first map: what waited for it starts."""
    st.session_state[MAP_SHOWN_KEY] = True
    held = st.session_state.pop(HELD_MODEL_KEY, None)
    if held is not None:
        context.model_loading(Path(held))  # imports torch and sets its threads itself
        # The report reruns the player's fragment only; the poll for the load is the page's.
        st.session_state[RUN_PAGE_KEY] = True
    else:
        warm_torch_in_background()


def _on_position() -> None:
    event = read_event(st.session_state.get("pb_player"))
    if event.reason == "shown":
        _map_shown()
    if event.frame is not None:
        current = state.playback_state(source)
        speed = event.speed if event.speed is not None else current.speed
        state.set_playback_state(source, PlaybackState(frame=event.frame, playing=bool(event.playing), speed=speed))


def _on_click() -> None:
    event = read_event(st.session_state.get("pb_player"))
    if event.clicked_track is not None:
        st.session_state[state.SELECTED_TRACK] = event.clicked_track
        current = state.playback_state(source)
        if event.clicked_frame is not None and not current.playing:
            state.set_playback_state(source, PlaybackState(frame=event.clicked_frame, playing=False, speed=current.speed))


def track_picker_key(selected: int | None) -> str:
    """The track picker's widget key while ``selected`` is the selected track."""
    return f"{TRACK_PICKER_KEY}:{selected}"


def _on_pick(key: str) -> None:
    if key != track_picker_key(st.session_state.get(state.SELECTED_TRACK)):
        return  # an earlier picker's value, sent again by the browser: the selection moved on
    st.session_state[state.SELECTED_TRACK] = st.session_state[key]


NO_FADE_CSS: Final[str] = "[data-testid='stElementContainer'][data-stale='true'] { opacity: 1 !important; transition: none !important; }"


def _jump() -> None:
    if st.session_state["pb_jump"] is not None:
        state.set_playback_state(source, jump_to_time(state.playback_state(source), st.session_state["pb_jump"], frame_rate, num_frames))
        # The browser owns the position while it plays: a new token tells it to take this one.
        st.session_state[START_TOKEN_KEY] = st.session_state.get(START_TOKEN_KEY, 0) + 1


# Streamlit fades an element while the run that will redraw it goes on: each stretch the player
# asks for would dim the map and the track below it for the whole round trip. Nothing here is
# stale in that sense (the player keeps playing what it has), so nothing fades.
st.html(f"<style>{NO_FADE_CSS}</style>")
options = options_ui(recording, models, labels is not None, on_jump=_jump)
model_outcome = predictions_ui(ctx, recording, labels, roadmap_path, models, options.model_choice)
predictions_cache = model_outcome.predictions
background = context.map_background_cached(recording, ctx.workspace)


@st.fragment
def player_ui() -> None:
    """The browser player and the selected track's details; reruns on the player's reports."""
    if st.session_state.pop(RUN_PAGE_KEY, False):
        st.rerun()  # the whole page, with the model's poll (the map stays on screen meanwhile)
    current = state.playback_state(source)
    selected = st.session_state.get(state.SELECTED_TRACK)
    frames = window_frames(current.frame, current.speed if current.playing else 1.0, frame_rate, num_frames)
    window = pack_window(
        scene,
        frames,
        shown_classes=options.shown_classes,
        show_excluded=options.show_excluded,
        predictions=predictions_cache,
        prediction_every=max(PREDICTION_EVERY_FRAMES, window_stride(current.speed)),
        exact_frame=current.frame,
        prediction_budget=PREDICTION_BUDGET_WINDOWS if current.playing else PAUSED_PREDICTION_BUDGET_WINDOWS,
    )
    timeline = None
    if selected is not None:
        event_frame, truth = _label_of(reviewed, int(selected))
        timeline = pack_timeline(
            _timeline_of(predictions_cache, int(selected)),
            track_id=int(selected),
            event_frame=event_frame,
            last_counted_frame=_last_counted(predictions_cache, event_frame),
            truth=truth,
        )
    player(
        "pb_player",
        PlayerSpec(
            player_id=f"{source.key}|{recording.recording_id}",
            extent_m=background.extent_m,
            background=background.uri,
            background_key=f"{source.key}|{recording.recording_id}|{background.uri is not None}",
            frame_rate_hz=frame_rate,
            num_frames=num_frames,
            window=window,
            trail_frames=int(options.trail_s * frame_rate),
            show_ids=options.show_ids,
            selected=selected,
            timeline=timeline,
            start=PlayerStart(
                token=st.session_state.setdefault(START_TOKEN_KEY, 0), frame=current.frame, playing=current.playing, speed=current.speed
            ),
            keys="playback",
            speeds=SPEEDS,
            max_height_share=0.56,
            report_shown=not st.session_state.get(MAP_SHOWN_KEY),
        ),
        on_position=_on_position,
        on_click=_on_click,
    )
    track_details_ui(recording, reviewed, predictions_cache, None if current.playing else current.frame)
    _write_url(current, st.session_state.get(state.SELECTED_TRACK))


def _write_url(current: PlaybackState, selected: int | None) -> None:
    """Put what is shown into the address (the frame only when paused: no churn while playing)."""
    fields = state.playback_url(source.key, None if current.playing else current.frame, selected, options.model_choice)
    # The model is always chosen and a playing frame keeps its last paused value: only a track can go.
    if state.TRACK_QUERY_PARAM not in fields and state.TRACK_QUERY_PARAM in st.query_params:
        del st.query_params[state.TRACK_QUERY_PARAM]
    for name, value in fields.items():
        if st.query_params.get(name) != value:
            st.query_params[name] = value


player_ui()
# Under the map, where the arrows' legend goes once they come: what the model brings would move
# the map if it were said above it.
if model_outcome.error is not None:
    st.error(model_outcome.error)
if model_outcome.to_load is not None:
    st.caption(f"⏳ Loading the model {escape_markdown(model_outcome.to_load.name)}: the arrows follow.")
    # Started once the browser has drawn the map (_map_shown): torch's imports would hold the
    # interpreter while the map is made and its widgets' scripts are served. Its poll waits too:
    # a fragment run every quarter second made the first map 0.1-0.2 s later.
    if st.session_state.get(MAP_SHOWN_KEY):
        st.session_state.pop(HELD_MODEL_KEY, None)
        context.model_loading(model_outcome.to_load)
        context.rerun_when_loaded(model_outcome.to_load)
    else:
        st.session_state[HELD_MODEL_KEY] = str(model_outcome.to_load)
if predictions_cache is not None:
    st.html(arrow_legend_html())
for note in model_outcome.notes:
    st.caption(note)
st.caption("Keys: space play/pause · ← → one frame · shift+← → 25 frames · click a vehicle to follow it, also while it plays")
