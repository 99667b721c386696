"""Review: check and correct the automatic labels track by track; every decision is stored at once."""

from __future__ import annotations

from pathlib import Path
from typing import Final

import pandas as pd
import streamlit as st

from intent_core.constants import MANEUVERS, STATUSES
from intent_core.errors import IntentError
from intent_core.experiments import model_data_notes
from intent_core.labelling.labels_csv import labels_csv_text
from intent_core.model.inference import ReviewPredictions, labels_fingerprint, mispredicted_windows, review_predictions
from intent_core.model.metrics import classification_metrics
from intent_core.roadmap import Roadmap, roadmap_filename
from intent_core.rounds import ROLE_ADJUDICATION, ROLE_REVIEW, ReviewRounds, decisions_csv_text
from intent_core.services.labels import sync_automatic_labels, write_frames_export
from intent_core.store import LabelStore, StaleEditError, maneuver_decision
from ui import context, state
from ui.keyboard import keyboard_shortcuts
from ui.model_views import confusion_figure
from ui.navigation import ensure_app_navigation
from ui.player import REVIEW_SPEEDS, PlayerSpec, PlayerStart, pack_window, player, read_event, review_loop_speed, window_frames
from ui.review import filter_queue, first_undecided, road_runs, table_edits
from ui.review_rounds import ROLE_KEY, agreement_ui, chosen_round, create_round_ui, decision_text, notes_text, round_choice_ui, round_work
from ui.state import escape_markdown

ensure_app_navigation()
st.title("Review")
ctx, recording = context.page_recording("No recording to review in `{data_dir}`.")
roadmap_path = ctx.roadmap_path(recording.location_id)
if roadmap_path is None:
    st.warning(
        f"No roadmap for location {recording.location_id} ({roadmap_filename(recording.location_id)}): draw one on the Roads page first."
    )
    st.stop()
try:
    result = context.labels_cached(ctx.source, recording, roadmap_path, ctx.workspace)
except IntentError as error:
    st.error(escape_markdown(error))
    st.stop()

REVIEW_FOCUS_TRACK = "rv_focus_track"
# Notices come and go; one fixed slot keeps the elements after it (the tabs) the same elements, so
# entering a name does not re-create the tabs (which would flicker and reset the open tab).
notices = st.container()
import_key = ("rv_imported", str(ctx.source.folder), ctx.source.key, str(roadmap_path), roadmap_path.stat().st_mtime)
rid = recording.recording_id
try:
    store = LabelStore(ctx.workspace.store_path, recording.dataset)
    if not st.session_state.get(str(import_key)):
        flagged = sync_automatic_labels(store, result.labels)
        st.session_state[str(import_key)] = True
        if flagged:
            notices.warning(f"The automatic labels changed under {flagged} track(s) you had decided: they are flagged for re-review.")
    table = store.table(rid)
    progress = store.progress(rid)
    rounds = ReviewRounds(store)
    round_names = rounds.names()
except IntentError as error:  # the store is locked, read-only or damaged: one sentence, and a way on
    st.error(escape_markdown(error))
    st.button("Try again", key="rv_store_retry")
    st.stop()
annotator = ctx.annotator
if not annotator:
    notices.info("Enter your annotator name in the sidebar: every decision is stored with it.")

reviewed, total = (int(progress.loc[rid, "reviewed"]), int(progress.loc[rid, "total"])) if rid in progress.index else (0, 0)
progress_text = f"recording {rid:02d}: {reviewed} / {total} tracks reviewed"
# A review round chosen on the Rounds tab: the queue is this annotator's work in it.
work = None
if (round_name := chosen_round(round_names)) is not None and annotator:
    work = round_work(rounds, round_name, st.session_state.get(ROLE_KEY) or ROLE_REVIEW, annotator, rid)
    reviewed, total = len(work.queue) - len(work.waiting), len(work.queue)
    progress_text = (
        f"round {work.name}, recording {rid:02d}: {len(work.queue)} to adjudicate"
        if work.role == ROLE_ADJUDICATION
        else f"round {work.name}, recording {rid:02d}: {reviewed} / {total} of your tracks decided"
    )

models = ctx.workspace.model_dirs()
context.watch_models(ctx.workspace, models)
review_tab, table_tab, export_tab, mistakes_tab, rounds_tab = st.tabs(["Review", "Table", "Export", "Mispredictions", "Rounds"])


def predictions_ui(model_choice: str | None, *, reviewed: bool = True) -> ReviewPredictions | None:
    """The chosen model's predictions on this recording's labels: the current (reviewed) ones,
    computed again when a decision changes them, or with ``reviewed=False`` the automatic ones,
    which no decision changes (the queue's guesses: a keypress never waits for the model)."""
    if not model_choice:
        return None
    labels = store.labels(rid) if reviewed else result.labels
    key = (model_choice, str(ctx.source.folder), rid, labels_fingerprint(labels), roadmap_path.stat().st_mtime)
    model = context.load_model_cached(Path(model_choice))
    return state.session_object(
        key,
        lambda: review_predictions(model, recording, labels, Roadmap.load(roadmap_path)),
        slot="rv_predictions" if reviewed else "rv_predictions_auto",
    )


with review_tab:
    # The filters fold away (they are set once, the decisions are made many times), so the track's
    # loop and its buttons fit a 1366x768 laptop screen; pills wrap instead of cutting chips off.
    progress_column, filters_column = st.columns([1, 2.2], vertical_alignment="center")
    progress_column.progress(reviewed / max(total, 1), text=progress_text)
    filters = filters_column.expander("Filters: status, maneuver, class, flagged, model", expanded=False)
    columns = filters.columns([1.4, 1.8, 1.4, 0.9, 1.4])
    statuses = columns[0].pills(
        "Status",
        STATUSES,
        selection_mode="multi",
        default=["auto", "accepted", "corrected", "rejected"],
        key="rv_status",
        wrap=True,
    )
    maneuvers = columns[1].pills("Maneuver", MANEUVERS, selection_mode="multi", default=list(MANEUVERS), key="rv_maneuvers", wrap=True)
    class_options = sorted(table["class"].unique())
    classes = columns[2].pills("Class", class_options, selection_mode="multi", default=class_options, key="rv_classes", wrap=True)
    flagged_only = columns[3].toggle("Flagged", key="rv_flagged", help="Only the tracks whose automatic label changed after a decision")
    # A model when there is one (the shipped one first, as on Playback): its guess beside each track.
    model_choice = columns[4].selectbox(
        "Model",
        [None, *[str(m) for m in models]],
        index=1 if models else 0,
        format_func=lambda p: "no model" if p is None else Path(p).name,
        key="rv_model",
    )
    disagree_only, max_confidence = False, 1.0
    predictions = None
    if model_choice:
        predicted = predictions_ui(model_choice, reviewed=False)
        predictions = predicted.per_track if predicted is not None and len(predicted.windows) else None
        left, right = filters.columns(2)
        disagree_only = left.toggle("Only where the model disagrees", key="rv_disagree")
        max_confidence = right.slider("Model confidence at most", 0.34, 1.0, 1.0, 0.01, key="rv_confidence")
    if work is not None:
        filters.caption(f"Round {escape_markdown(work.name)}: the queue is your work in it, and these filters are off.")
        queue = work.queue
    else:
        queue = filter_queue(
            table, statuses=statuses, maneuvers=maneuvers, classes=classes, flagged_only=flagged_only,
            predictions=predictions, disagree_only=disagree_only, max_confidence=max_confidence,
        )  # fmt: skip
    # Each queue keeps its own place (the ordinary one, and each round's review and adjudication).
    position_key = state.REVIEW_POSITION if work is None else f"{state.REVIEW_POSITION}:{work.name}:{work.role}"
    state.show_flash("rv", toast=True)  # also when the last decision emptied the queue
    if not queue:
        if work is None:
            st.info("No track matches these filters.")
        else:
            elsewhere = ", ".join(f"recording {r:02d} ({n})" for r, n in sorted(work.elsewhere.items()))
            st.info(
                f"Round {escape_markdown(work.name)}: nothing {'to adjudicate' if work.role == ROLE_ADJUDICATION else 'of yours to review'} "
                f"in recording {rid:02d}."
                + (f" Waiting for you: {elsewhere} (choose it in the sidebar)." if elsewhere else " Nothing waits for you.")
            )
    else:
        focus = st.session_state.pop(REVIEW_FOCUS_TRACK, None)
        if focus in queue:  # undo: back to the track undone
            st.session_state[position_key] = queue.index(focus)
        if position_key not in st.session_state:  # a new session resumes where the work is
            st.session_state[position_key] = first_undecided(queue, table) if work is None else queue.index((work.waiting or queue)[0])
        position = int(st.session_state[position_key]) % len(queue)
        track_id = queue[position]
        row = table.set_index("track_id").loc[track_id]
        # The annotator's own decision in the round (a reviewer's; an adjudicator has none to show).
        mine = rounds.own_decision(work.name, rid, track_id, annotator) if work is not None and work.role == ROLE_REVIEW else None

        def decide(advance: bool = True, **change) -> None:
            try:
                if work is None:
                    saved = store.decide(rid, track_id, expected_version=int(row["version"]), annotator=annotator, **change)
                    unchanged = saved.values["decision"] is None
                else:  # a round: the reviewer's decision, or the adjudicator's
                    rounds.decide(work.name, rid, track_id, annotator, role=work.role, **change)
                    unchanged = False
                what = change.get("status") or "saved"
                if change.get("maneuver"):
                    what += f" as {change['maneuver']}"
                if unchanged:
                    what = "nothing changed"
                state.flash(
                    "rv", "success", f"Track {track_id}: {what}{' (adjudicated)' if work and work.role == ROLE_ADJUDICATION else ''}"
                )
                if advance:  # a verdict moves on; a note or an event frame stays on the track
                    st.session_state[position_key] = position + 1
            except StaleEditError as error:
                state.flash("rv", "error", str(error))
            except IntentError as error:
                state.flash("rv", "error", str(error))

        def move(step: int) -> None:
            st.session_state[position_key] = position + step

        def undo() -> None:
            try:
                if work is None:
                    undone = store.undo_last(annotator) if annotator else None
                    where = None if undone is None else (undone.recording_id, undone.track_id)
                else:
                    taken = rounds.undo_last(work.name, annotator)
                    where = None if taken is None else (taken.recording_id, taken.track_id)
            except IntentError as error:
                state.flash("rv", "error", str(error))
                return
            if where is not None and where[0] == rid:
                st.session_state[REVIEW_FOCUS_TRACK] = where[1]
            state.flash("rv", *(("success", f"Undid the last decision on track {where[1]}.") if where else ("info", "Nothing to undo.")))

        # One row of buttons as wide as their labels (ten equal columns cut "Unknown" and
        # "Previous" at 1366 px), wrapping where the window is narrower still.
        actions = st.container(horizontal=True, wrap=True, gap="small", key="rv_actions")
        actions.button(
            "Accept", key="rv_accept", type="primary", on_click=decide, kwargs={"status": "accepted"}, disabled=not annotator, help="a"
        )
        for maneuver, label, key in zip(
            ("straight", "left", "right", "u_turn", "unknown"),
            ("Straight", "Left", "Right", "U-turn", "Unknown"),
            ("s", "l", "r", "t", "k"),
            strict=True,
        ):
            actions.button(
                label,
                key=f"rv_{maneuver}",
                on_click=decide,
                kwargs=maneuver_decision(row["auto_maneuver"], row["auto_event_frame"], maneuver),
                disabled=not annotator,
                help=key,
            )
        actions.button("Reject", key="rv_reject", on_click=decide, kwargs={"status": "rejected"}, disabled=not annotator, help="x")
        actions.button("Previous", key="rv_prev", on_click=move, args=(-1,), help="p or ←")
        actions.button("Next", key="rv_next", on_click=move, args=(1,), help="n or →")
        actions.button("Undo", key="rv_undo", on_click=undo, disabled=not annotator, help="u")
        keyboard_shortcuts(
            {
                "a": ["Accept"],
                "s": ["Straight"],
                "l": ["Left"],
                "r": ["Right"],
                "t": ["U-turn"],
                "k": ["Unknown"],
                "x": ["Reject"],
                "p": ["Previous"],
                "ArrowLeft": ["Previous"],
                "n": ["Next"],
                "ArrowRight": ["Next"],
                "u": ["Undo"],
            }
        )
        # The track's header comes after the buttons, so they stay in place from track to track.
        automatic = (
            f"automatic: **{row['auto_maneuver'] or '–'}** (event {row['auto_event_frame'] if pd.notna(row['auto_event_frame']) else '–'})"
        )
        if work is None:
            st.markdown(
                f"### Track {track_id} · {row['class']} · {position + 1} of {len(queue)}\n"
                f"status **{row['status']}**{' · ⚑ flagged: the automatic label changed' if row['needs_review'] else ''} · {automatic} · "
                f"current: **{row['maneuver'] or '–'}** (event {row['event_frame'] if pd.notna(row['event_frame']) else '–'})"
                f"{' · by ' + escape_markdown(row['annotator']) if row['annotator'] else ''}{' · excluded: ' + row['excluded'] if row['excluded'] else ''}"
            )
        elif work.role == ROLE_ADJUDICATION:
            pair = rounds.adjudication_queue(work.name, annotator, rid).set_index("track_id").loc[track_id]
            st.markdown(
                f"### Track {track_id} · {row['class']} · {position + 1} of {len(queue)}\n"
                f"round **{escape_markdown(work.name)}**, adjudicate · {automatic} · "
                f"{escape_markdown(pair['first'])}: {decision_text(pair['first_decision'])} · "
                f"{escape_markdown(pair['second'])}: {decision_text(pair['second_decision'])}"
            )
        else:
            # Blind: a double track's other decision stays hidden, and so does the labels row.
            st.markdown(
                f"### Track {track_id} · {row['class']} · {position + 1} of {len(queue)}\n"
                f"round **{escape_markdown(work.name)}**, {'double review (blind)' if track_id in work.double else 'single review'} · {automatic} · "
                f"yours: {decision_text(mine)}"
            )
        rows = recording.tracks.index[recording.tracks["trackId"] == track_id].to_numpy()
        frames = recording.tracks["frame"].to_numpy()[rows]
        roads = result.roads.road.astype(str).to_numpy()[rows]
        guess = ""
        if predictions is not None and track_id in set(predictions["trackId"]):
            prediction = predictions.set_index("trackId").loc[track_id]
            guess = (
                f" · Model: **{prediction['predicted']}** ({prediction['confidence']:.0%}) on the last window before the horizon "
                "of the automatic event"
            )
        # One line for both: at 1366x768 a second one pushed the loop's foot below the screen.
        st.caption(
            "Roads: " + " → ".join(f"{label} ({last - first + 1} frames)" for label, first, last in road_runs(roads, frames)) + guess
        )

        scene = context.scene_cached(ctx.source, recording, result, roadmap_path)
        background = context.map_background_cached(recording, ctx.workspace)
        first, last = int(frames.min()), int(frames.max())
        loop_frame = int(st.session_state.get("rv_frame", first))
        if not first <= loop_frame <= last:
            loop_frame = first

        def _on_loop_position() -> None:
            event = read_event(st.session_state.get("rv_player"))
            if event.frame is not None:
                st.session_state["rv_frame"] = event.frame

        left, right = st.columns([3, 1])
        with left:
            # The same player as Playback, looping the track from entry to exit: the browser plays
            # it, so no rerun can swallow a click on the buttons beside it.
            player(
                "rv_player",
                PlayerSpec(
                    player_id=f"{ctx.source.key}|{rid}|{track_id}",
                    extent_m=background.extent_m,
                    background=background.uri,
                    background_key=f"{ctx.source.key}|{rid}",
                    frame_rate_hz=recording.meta.frame_rate_hz,
                    num_frames=recording.num_frames,
                    window=pack_window(
                        scene, window_frames(loop_frame, 1.0, recording.meta.frame_rate_hz, recording.num_frames, loop=(first, last))
                    ),
                    trail_frames=int(2 * recording.meta.frame_rate_hz),
                    show_ids=True,
                    selected=int(track_id),
                    show_strip=False,
                    start=PlayerStart(
                        token=0, frame=loop_frame, playing=False, speed=review_loop_speed(first, last, recording.meta.frame_rate_hz)
                    ),
                    loop=(first, last),
                    keys="review",
                    speeds=REVIEW_SPEEDS,
                    max_height_share=0.42,  # the loop, its controls and the buttons above fit 768 px
                ),
                on_position=_on_loop_position,
                on_click=lambda: None,
            )
        with right:
            if work is not None and work.role == ROLE_ADJUDICATION:  # both reviewers' notes, beside the loop
                st.caption(notes_text({pair["first"]: pair["first_decision"], pair["second"]: pair["second_decision"]}))
            st.caption("Space plays or pauses the loop; pause where the event is, then set it.")
            chosen_frame = int(st.session_state.get("rv_frame", first))
            st.button(
                f"Set event frame to {chosen_frame}",
                key="rv_set_event",
                on_click=decide,
                kwargs={"event_frame": chosen_frame, "advance": False},
                disabled=not annotator,
            )
            note_key = f"rv_note_{track_id}" if work is None else f"rv_note_{work.name}:{work.role}:{track_id}"
            # In a round the box holds your own round note (blind: never the labels row's, which
            # an agreed double track's two notes fill).
            st.text_area("Note", value=row["note"] if work is None else (mine.note if mine is not None else ""), key=note_key)
            # The callback reads the box when the button is pressed: kwargs built here would hold
            # the value of the previous run, before the text typed just now.
            st.button(
                "Save note",
                key="rv_save_note",
                on_click=lambda: decide(advance=False, note=st.session_state.get(note_key, "")),
                disabled=not annotator,
            )
        # Under the loop: the buttons' own tooltips say the same, and the loop keeps its place above.
        st.caption("Keys: a accept · s/l/r straight/left/right · t u-turn · k unknown · x reject · n/→ next · p/← previous · u undo")

TABLE_HEIGHT_PX: Final[int] = 640

with table_tab:
    if work is None:
        st.caption("Edit maneuver, status or note in place: each change is saved through the label store, with the audit, at once.")
    else:  # an edit here would bypass the round (no round decision, no agreement, no adjudication)
        st.caption(f"Working on round {escape_markdown(work.name)}: the table is read-only; decide on the Review tab.")
    editor_key = f"rv_editor_{rid}_{st.session_state.get('rv_editor_round', 0)}"
    shown = table[["track_id", "class", "excluded", "auto_maneuver", "maneuver", "status", "note", "annotator", "updated_at", "version"]]
    # Tall enough for most of a recording's tracks at once (it showed 10 rows in half a screen).
    edited = st.data_editor(
        shown, key=editor_key, hide_index=True, width="stretch", height=TABLE_HEIGHT_PX,
        disabled=True if work is not None else ["track_id", "class", "excluded", "auto_maneuver", "annotator", "updated_at", "version"],
        column_config={
            "maneuver": st.column_config.SelectboxColumn("maneuver", options=list(MANEUVERS)),
            "status": st.column_config.SelectboxColumn("status", options=list(STATUSES)),
            "version": None,
        },
    )  # fmt: skip
    changes = table_edits(shown, edited)
    if changes:
        problems, saved = [], []
        for change in changes:
            values = {key: change[key] for key in ("maneuver", "status", "note") if key in change}
            try:
                store.decide(rid, change["track_id"], expected_version=change["version"], annotator=annotator, **values)
                saved.append(int(change["track_id"]))
            except IntentError as error:
                problems.append(str(error))
        st.session_state["rv_editor_round"] = st.session_state.get("rv_editor_round", 0) + 1
        st.session_state["rv_table_problems"] = problems
        if saved:  # each edit is confirmed, as the buttons' decisions are
            state.flash("rv_table", "success", f"Saved {', '.join(f'track {t}' for t in saved)} in the label store.")
        st.rerun()
    state.show_flash("rv_table", toast=True)
    for problem in st.session_state.pop("rv_table_problems", []):
        st.error(problem)

with export_tab:
    overall = store.progress()
    if not overall.empty:
        st.markdown("**Progress per recording** (tracks to review exclude pedestrians, bicycles and parked cars)")
        st.dataframe(overall.rename_axis("recording").reset_index(), hide_index=True)
    this_csv = labels_csv_text(store.labels(rid)).encode()
    all_labels = store.labels()
    # A download reruns nothing (on_click="ignore"): the page stays as it is.
    st.download_button(
        f"Labels CSV of recording {rid:02d}",
        this_csv,
        file_name=f"{rid:02d}_labels.csv",
        mime="text/csv",
        key="rv_dl_one",
        on_click="ignore",
    )
    st.download_button(
        f"Labels CSV of all {all_labels['recordingId'].nunique()} recordings in the store",
        labels_csv_text(all_labels).encode(),
        file_name="labels.csv",
        mime="text/csv",
        key="rv_dl_all",
        on_click="ignore",
    )
    if st.button("Prepare the per-frame CSV of this recording", key="rv_frames"):
        path = write_frames_export(result, store.labels(rid), ctx.workspace.exports_dir / f"{rid:02d}_frames.csv")
        st.session_state["rv_frames_path"] = str(path)
    frames_path = st.session_state.get("rv_frames_path")
    if frames_path and Path(frames_path).is_file() and Path(frames_path).name.startswith(f"{rid:02d}_"):
        st.download_button(
            "Per-frame CSV (corrected labels)",
            Path(frames_path).read_bytes(),
            file_name=Path(frames_path).name,
            mime="text/csv",
            key="rv_dl_frames",
            on_click="ignore",
        )
    round_decisions = rounds.decisions_csv_table(recording_ids=[rid])
    if len(round_decisions):
        st.download_button(
            f"Per-decision CSV of recording {rid:02d} ({len(round_decisions)} review-round decisions)",
            decisions_csv_text(round_decisions).encode(),
            file_name=f"{rid:02d}_decisions.csv",
            mime="text/csv",
            key="rv_dl_decisions",
            on_click="ignore",
        )
    st.caption(
        "The same from the command line: `python -m intent_core export --data DIR --recording ID --out labels.csv --frames-out frames.csv"
        " --decisions-out decisions.csv`."
    )

with mistakes_tab:
    chosen = st.selectbox(
        "Model",
        [None, *[str(m) for m in models]],
        format_func=lambda p: "choose a model" if p is None else Path(p).name,
        key="rv_mis_model",
    )
    if chosen:
        predicted = predictions_ui(chosen)
        windows, probabilities = predicted.windows, predicted.probabilities
        for note in model_data_notes(context.load_model_cached(Path(chosen)), ctx.data_dir, [recording]):
            st.warning(escape_markdown(note))
        if windows is None or len(windows) == 0:
            st.info("No labelled straight/left/right windows in this recording.")
        else:
            metrics = classification_metrics(windows.label, probabilities, windows.time_to_event_s)
            left, right = st.columns([1, 2])
            left.metric("Window accuracy", f"{metrics['accuracy']:.1%}", help=f"{metrics['n']} windows on the current labels")
            left.plotly_chart(confusion_figure(metrics), key="rv_mis_confusion")
            wrong = mispredicted_windows(windows, probabilities)
            right.markdown(f"**{len(wrong)} mispredicted windows**, surest first")
            selection = right.dataframe(
                wrong, hide_index=True, on_select="rerun", selection_mode="single-row", key="rv_mis_table", height=320
            )
            picked = selection.selection.rows if selection else []
            if picked:
                pick = wrong.iloc[picked[0]]
                if right.button(f"Open track {int(pick['trackId'])} at frame {int(pick['endFrame'])} in Playback", key="rv_open"):
                    state.open_in_playback(ctx.source, int(pick["endFrame"]), int(pick["trackId"]), model=chosen)

with rounds_tab:
    st.caption(
        "A review round gives part of the tracks to two annotators, blind: each sees only their own decision until both "
        "have decided. Where they disagree, an adjudicator decides. The labels hold the final decision."
    )
    chosen_round = round_choice_ui(rounds, annotator)
    if chosen_round is not None:
        agreement_ui(rounds, chosen_round)
    create_round_ui(ctx, store)
    st.caption(
        "From the command line: `python -m intent_core round create NAME --data DIR --recordings 1,2 --annotators ana,bo` and `agreement --round NAME`."
    )
