"""Roads: draw a location's road regions and heading ranges on the map; the labels update live."""

from __future__ import annotations

import copy
import json
from collections.abc import Callable

import numpy as np
import pandas as pd
import streamlit as st

from intent_core.constants import MANEUVERS
from intent_core.data.map_roadmap import roadmap_for_location
from intent_core.errors import IntentError, RoadmapError
from intent_core.labelling import label_recording, suggest_for_polygon
from intent_core.labelling.coverage import changed_tracks, coverage
from intent_core.labelling.headings import DEFAULT_MARGIN_DEG, DEFAULT_MIN_WIDTH_DEG, moving_vehicle_headings
from intent_core.maps.from_map import describe_from_map
from intent_core.roadmap import HeadingRange, Roadmap, roadmap_filename, save_workspace_roadmap, workspace_roadmap_path
from ui import context, state
from ui.figures import background_data_uri
from ui.navigation import ensure_app_navigation
from ui.road_figures import heading_rose, region_map_figure
from ui.roads import (
    empty_roadmap,
    lasso_to_polygon,
    region_form_key,
)
from ui.state import escape_markdown

ensure_app_navigation()
st.title("Roads")
ctx, recording = context.page_recording("No recording in `{data_dir}`: the editor draws on a recording of the location.")

location = recording.location_id
saved_path = ctx.roadmap_path(location)
target_path = workspace_roadmap_path(location, ctx.workspace, ctx.dataset_name)
work_key, saved_key, version_key = f"rd_work_{location}", f"rd_saved_{location}", f"rd_work_version_{location}"
if work_key not in st.session_state:
    try:
        saved = Roadmap.load(saved_path).to_dict() if saved_path else empty_roadmap(location)
    except RoadmapError as error:
        st.error(f"The saved roadmap cannot be used ({escape_markdown(error)}); starting from an empty one.")
        saved = empty_roadmap(location)
    st.session_state[work_key], st.session_state[saved_key] = saved, copy.deepcopy(saved)
work: dict = st.session_state[work_key]


def _shown() -> tuple[int, str]:
    """What the page's messages speak of: the working roadmap's version and the saved roadmap."""
    return st.session_state.get(version_key, 0), json.dumps(st.session_state[saved_key], sort_keys=True)


def _flash(kind: str, text: str) -> None:
    """A message that stays up until the roadmaps change (an edit, a save, a revert, an upload),
    not for one run only."""
    state.flash("rd", kind, text, until=_shown())


def _set_work(data: dict) -> None:
    st.session_state[work_key] = data
    st.session_state[version_key] = st.session_state.get(version_key, 0) + 1


def _apply(edit: Callable[[Roadmap], Roadmap]) -> None:
    """Run one edit (a Roadmap method) on the working roadmap; a rejected edit leaves it untouched."""
    try:
        _set_work(edit(Roadmap.from_dict(copy.deepcopy(st.session_state[work_key]), source="the edited roadmap")).to_dict())
        _flash("success", "Roadmap updated (not saved yet).")
    except (RoadmapError, ValueError) as error:
        _flash("error", str(error))


def _add_pending() -> None:
    session = st.session_state
    # Checked here, not by disabling the button: a name typed and not yet sent (no Enter, no blur)
    # reaches the server with the click, so one click adds the region.
    if not str(session.get("rd_name", "")).strip():
        _flash("error", "Name the region first (for example N_in).")
        return
    heading = HeadingRange(float(session["rd_lo"]), float(session["rd_hi"]))
    _apply(lambda roadmap: roadmap.with_road(session["rd_name"], session["rd_pending"], heading))
    if session.get("rd_message", ("",))[0] == "success":  # the edit was taken (state.flash's slot)
        _forget_pending()


def _forget_pending() -> None:
    """Drop the drawn region and its form, so the next lasso starts with an empty one."""
    for key in ("rd_pending", "rd_name", "rd_lo", "rd_hi"):
        st.session_state.pop(key, None)


def _apply_region_edit(chosen: str, form: str) -> None:
    session = st.session_state
    new_id, heading = session[f"rd_rename_{form}"], (session[f"rd_lo_{form}"], session[f"rd_hi_{form}"])
    _apply(lambda roadmap: roadmap.with_road_changed(chosen, new_id=new_id, heading=heading))


def _save() -> None:
    """Save the working roadmap (the previous file to ``.bak``); a callback, so the page drawn next
    already shows it saved."""
    work = st.session_state[work_key]
    try:
        _, backup = save_workspace_roadmap(Roadmap.from_dict(copy.deepcopy(work), source=target_path.name), ctx.workspace, ctx.dataset_name)
    except (RoadmapError, OSError) as error:
        _flash("error", f"Not saved: {error}")
        return
    st.session_state[saved_key] = copy.deepcopy(work)
    _forget_upload()  # what it loaded is saved now: its "save to keep it" is done
    _flash("success", f"Saved to {target_path}" + (f" (the previous version is in {backup.name})." if backup else "."))


def _forget_upload() -> None:
    """The uploader forgets its file (a fresh uploader under a new key); what the upload said goes
    with the roadmaps' change (:func:`_flash`)."""
    st.session_state["rd_upload_round"] = st.session_state.get("rd_upload_round", 0) + 1


def _revert() -> None:
    """Back to the saved roadmap; the uploader forgets its file (a fresh one under a new key)."""
    _set_work(copy.deepcopy(st.session_state[saved_key]))
    _forget_upload()


def _start_from_map() -> None:
    """Replace the working roadmap with one made from the location's lanelet2 map (not saved yet);
    refused while there are unsaved edits, so none is lost."""
    if st.session_state[work_key] != st.session_state[saved_key]:
        _flash("error", "You have unsaved changes: save or revert them first, then start from the map.")
        return
    try:
        roadmap, map_path = roadmap_for_location(ctx.data_dir, location, dataset=ctx.dataset_name, traffic=recording)
    except IntentError as error:
        _flash("error", f"Cannot start from the map: {error}")
        return
    _set_work(roadmap.to_dict())
    _forget_upload()
    _flash("success", f"Started from {map_path.name}: {len(roadmap.roads)} regions, one per arm and direction (not saved yet).")


def _set_transition() -> None:
    session = st.session_state
    maneuver = session["rd_t_maneuver"]
    entry, exit_ = session["rd_t_entry"], session["rd_t_exit"]
    _apply(lambda roadmap: roadmap.with_transition(entry, exit_, None if maneuver == "(geometry)" else maneuver))


st.caption(
    f"Location {location} · {len(work['roads'])} regions · "
    + (f"saved in `{saved_path}`" if saved_path else "no roadmap saved yet: draw one from nothing")
    + (" · **unsaved changes**" if work != st.session_state[saved_key] else "")
)
state.show_flash("rd", token=_shown())

files = st.columns([1, 1, 1, 1.3, 2])
files[0].button("Save", type="primary", key="rd_save", on_click=_save)
files[1].download_button(
    "Download JSON", json.dumps(work, indent=2) + "\n", file_name=roadmap_filename(location), mime="application/json", key="rd_download"
)
files[2].button("Revert to saved", key="rd_revert", on_click=_revert)
files[3].button(
    "Start from the map", key="rd_from_map", on_click=_start_from_map,
    help="Regions and heading ranges from the location's lanelet2 map: one per approach arm and direction, the junction left out.",
)  # fmt: skip
upload = files[4].file_uploader(
    "Upload a roadmap", type=["json"], key=f"rd_upload_{st.session_state.get('rd_upload_round', 0)}", label_visibility="collapsed"
)
if upload is not None and st.session_state.get("rd_uploaded") != upload.file_id:
    st.session_state["rd_uploaded"] = upload.file_id
    try:
        uploaded = Roadmap.loads(upload.getvalue(), source=upload.name)
        if uploaded.location_id != location:
            raise RoadmapError(f"{upload.name} is for location {uploaded.location_id}, not {location}.")
        _set_work(uploaded.to_dict())
        _flash("success", f"Loaded {upload.name}; save to keep it.")
    except IntentError as error:  # every project error of an upload, not only a bad roadmap
        _flash("error", f"Upload refused, the current roadmap is unchanged: {error}")
    st.rerun()

# Live labels of this recording with the working roadmap, against the saved one. They are kept by
# the roadmap's content: a rerun that changed no region (a pick, a toggle) does not relabel.
working_roadmap = Roadmap.from_dict(copy.deepcopy(work))
result = state.session_object(
    ("rd_live", str(ctx.source.folder), ctx.source.key, json.dumps(work, sort_keys=True)),
    lambda: label_recording(recording, working_roadmap, check_location=False),
    slot="rd_live_labels",
)
saved_json = json.dumps(st.session_state[saved_key], sort_keys=True)
saved_labels_key = f"rd_saved_labels_{location}_{ctx.source.key}"
if st.session_state.get(saved_labels_key, (None,))[0] != saved_json:
    # The saved roadmap changes only on save, revert or upload: label with it once, not per rerun.
    st.session_state[saved_labels_key] = (
        saved_json,
        label_recording(recording, Roadmap.from_dict(json.loads(saved_json)), check_location=False).labels,
    )
saved_labels = st.session_state[saved_labels_key][1]
report = coverage(result)
changes = changed_tracks(saved_labels, result.labels)

map_column, side = st.columns([3, 2])
with map_column:
    highlight = None
    focus = st.session_state.get("rd_focus_track")
    if focus is not None:
        rows = recording.tracks[recording.tracks["trackId"] == focus]
        highlight = (rows["xCenter"].to_numpy(), rows["yCenter"].to_numpy())
    figure = region_map_figure(
        recording, work["roads"], background=background_data_uri(recording), pending=st.session_state.get("rd_pending"), highlight=highlight
    )
    event = st.plotly_chart(figure, key="rd_map", on_select="rerun", selection_mode=("lasso",), config={"displaylogo": False})
    lassos = ((event or {}).get("selection") or {}).get("lasso") or []
    if lassos:
        path = lassos[-1]
        signature = (tuple(path.get("x", [])[:3]), len(path.get("x", [])))
        if st.session_state.get("rd_last_lasso") != signature:
            st.session_state["rd_last_lasso"] = signature
            try:
                polygon = lasso_to_polygon(path["x"], path["y"])
                _forget_pending()  # a new region gets a new form, not the last one's name and range
                st.session_state["rd_pending"] = polygon
            except ValueError as error:
                st.error(escape_markdown(error))
            st.rerun()
    st.caption("Draw a region with the lasso (drag on the map), then name it and set its heading range on the right.")

with side:
    pending = st.session_state.get("rd_pending")
    if pending:
        st.markdown(f"**New region** ({len(pending)} vertices)")
        headings = moving_vehicle_headings(pending, recording.tracks, recording.tracks_meta)
        suggestions = suggest_for_polygon(pending, recording.tracks, recording.tracks_meta)
        st.session_state.setdefault("rd_lo", 0.0)
        st.session_state.setdefault("rd_hi", 360.0)
        for index, suggestion in enumerate(suggestions):
            lo, hi = suggestion.heading.lo_deg, suggestion.heading.hi_deg
            if st.button(
                f"Use {suggestion.describe()}",
                key=f"rd_suggest_{index}",
                help=f"The shortest range over 99% of this direction's moving rows ({suggestion.share:.0%} of the "
                f"{len(headings):,} in the region), widened by {DEFAULT_MARGIN_DEG:g}° each side and at least "
                f"{DEFAULT_MIN_WIDTH_DEG:g}° wide: vehicles turning out at the junction edge head off the road's axis.",
            ):
                st.session_state["rd_lo"], st.session_state["rd_hi"] = lo, hi
        left, right = st.columns(2)
        lo = left.number_input("Heading from (°)", 0.0, 360.0, key="rd_lo", step=1.0)
        hi = right.number_input("to (°)", 0.0, 360.0, key="rd_hi", step=1.0, help="A range from 342 to 52 wraps through 0.")
        st.plotly_chart(heading_rose(headings, [(lo, hi)]), key="rd_rose")
        name = st.text_input("Region name", key="rd_name", placeholder="e.g. N_in")
        add, discard = st.columns(2)
        add.button("Add region", type="primary", key="rd_add", on_click=_add_pending)
        discard.button("Discard", key="rd_discard", on_click=_forget_pending)
    elif work["roads"]:
        st.markdown("**Regions**")
        ids = [road["id"] for road in work["roads"]]
        chosen = st.selectbox("Region", ids, key="rd_region")
        road = next(r for r in work["roads"] if r["id"] == chosen)
        form = region_form_key(chosen, st.session_state.get(version_key, 0))
        new_name = st.text_input("Name", value=chosen, key=f"rd_rename_{form}")
        left, right = st.columns(2)
        lo = left.number_input("Heading from (°)", 0.0, 360.0, float(road["heading"][0]), key=f"rd_lo_{form}")
        hi = right.number_input("to (°)", 0.0, 360.0, float(road["heading"][1]), key=f"rd_hi_{form}")
        st.plotly_chart(
            heading_rose(moving_vehicle_headings(road["polygon"], recording.tracks, recording.tracks_meta), [(lo, hi)]), key="rd_rose_edit"
        )
        buttons = st.columns(3)
        # Callbacks: one run per click (the edit, then the page drawn with it), reading the boxes
        # when the button is pressed.
        buttons[0].button("Apply", key="rd_apply", type="primary", on_click=_apply_region_edit, args=(chosen, form))
        buttons[1].button("Duplicate", key="rd_duplicate", on_click=_apply, args=(lambda roadmap: roadmap.with_road_copied(chosen),))
        buttons[2].button("Delete", key="rd_delete", on_click=_apply, args=(lambda roadmap: roadmap.without_road(chosen),))
    else:
        st.info("No region yet: draw the first one with the lasso.")

    from_map_facts = describe_from_map(work.get("fromMap") or {})
    if from_map_facts:
        # The method's guesses, said where the user decides whether to keep the regions.
        with st.container(border=True, key="rd_from_map_facts"):
            st.markdown("**From the map**")
            for line in from_map_facts:
                st.text(line)
            st.text(f"Moving-vehicle rows on no road (this recording): {report.unknown_row_share:.1%}.")

    st.markdown("**Labels of this recording with these regions**")
    counts = ", ".join(f"{name} {count}" for name, count in sorted(report.maneuver_counts.items())) or "none"
    st.markdown(f"{counts} · unknown rows of moving vehicles **{report.unknown_row_share:.1%}** · "
                f"no entry road: {len(report.without_entry)} · no exit road: {len(report.without_exit)}")  # fmt: skip
    if changes.empty:
        st.caption("No track's label differs from the saved roadmap.")
    else:
        st.caption(f"{len(changes)} tracks labelled differently than with the saved roadmap: pick one to see it on the map.")
        # Short headers and narrow columns: all five fit the side column (eventFrame_now was cut off).
        st.dataframe(
            changes, hide_index=True, height=160, width="stretch", key="rd_changes",
            column_config={
                "trackId": st.column_config.NumberColumn("track", width="small"),
                "maneuver_saved": st.column_config.TextColumn("saved", width="small"),
                "maneuver_now": st.column_config.TextColumn("now", width="small"),
                "eventFrame_saved": st.column_config.NumberColumn("event saved", width="small"),
                "eventFrame_now": st.column_config.NumberColumn("event now", width="small"),
            },
        )  # fmt: skip
    candidates = sorted(set(changes["trackId"].tolist()) | set(report.without_exit) | set(report.without_entry))
    if candidates:
        picked = st.selectbox(
            "Show track on the map", [None, *candidates], key="rd_focus_pick", format_func=lambda t: "none" if t is None else f"track {t}"
        )
        if picked != st.session_state.get("rd_focus_track"):
            st.session_state["rd_focus_track"] = picked
            st.rerun()

if len(work["roads"]) >= 2:
    with st.expander("Transitions: entry × exit → maneuver (overrides of the geometry)"):
        table = working_roadmap.maneuver_table()
        overrides = {(t["from"], t["to"]): t["maneuver"] for t in work.get("transitions", [])}
        rows = [
            {"entry": entry, "exit": exit_, "geometry": working_roadmap.geometric_maneuver(entry, exit_), "override": overrides.get((entry, exit_), ""),
             "used": table.loc[entry, exit_]}
            for entry in table.index for exit_ in table.columns if entry != exit_
        ]  # fmt: skip
        st.dataframe(pd.DataFrame(rows), hide_index=True, height=220)
        columns = st.columns(4)
        entry = columns[0].selectbox("Entry", table.index.tolist(), key="rd_t_entry")
        exit_ = columns[1].selectbox("Exit", table.columns.tolist(), key="rd_t_exit")
        maneuver = columns[2].selectbox("Maneuver", ["(geometry)", *MANEUVERS], key="rd_t_maneuver")
        columns[3].button("Set", key="rd_t_set", on_click=_set_transition)

st.caption(f"Roadmap coordinates are dataset metres; saved to `{target_path}`, which takes precedence over the data folder's roadmap. "
           f"{np.count_nonzero(result.labels['excluded'] == '')} vehicles are labelled live on every change.")  # fmt: skip
