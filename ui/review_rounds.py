"""Review rounds on the Review page: the round an annotator works on, the form that makes one, its
agreement tables and heat map. The rounds themselves are :mod:`intent_core.rounds`'."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Final

import pandas as pd
import streamlit as st

from intent_core.errors import IntentError
from intent_core.rounds import (
    CATEGORIES,
    DEFAULT_TOLERANCE_S,
    ROLE_ADJUDICATION,
    ROLE_REVIEW,
    ReviewRounds,
    RoundDecision,
    round_candidates,
)
from intent_core.services.labels import sync_automatic_labels
from intent_core.store import LabelStore
from ui import context
from ui.state import escape_markdown, flash, show_flash

ROUND_KEY: Final[str] = "rv_round"
_CREATED_KEY: Final[str] = "rv_round_created"
ROLE_KEY: Final[str] = "rv_round_role"
ROLE_LABELS: Final[dict[str, str]] = {ROLE_REVIEW: "review my tracks", ROLE_ADJUDICATION: "adjudicate disagreements"}


@dataclass(frozen=True)
class RoundWork:
    """What the Review tab works on in a round: the round, the role, and this recording's queue."""

    name: str
    role: str
    queue: list[int]
    """This recording's track ids for the annotator: their round tracks (review) or the tracks
    waiting for adjudication."""
    waiting: list[int]
    """Those of ``queue`` that still wait for this annotator."""
    elsewhere: dict[int, int]
    """Tracks waiting for the annotator in the round's other recordings (recording id -> count)."""
    double: set[int]
    """This recording's round tracks that two annotators review."""


def round_work(rounds: ReviewRounds, name: str, role: str, annotator: str, recording_id: int) -> RoundWork:
    """The queue of ``annotator`` in round ``name`` as ``role``, on recording ``recording_id``."""
    tracks = rounds.tracks(name)
    double = {
        int(t) for r, t, d in zip(tracks["recording_id"], tracks["track_id"], tracks["double"], strict=True) if r == recording_id and d
    }
    if role == ROLE_ADJUDICATION:
        queue_frame = rounds.adjudication_queue(name, annotator)
        here = queue_frame[queue_frame["recording_id"] == recording_id]
        queue = [int(t) for t in here["track_id"]]
        others = queue_frame[queue_frame["recording_id"] != recording_id].groupby("recording_id").size()
        return RoundWork(name, role, queue, list(queue), {int(r): int(n) for r, n in others.items()}, double)
    mine = tracks[[annotator in who for who in tracks["reviewers"]]]
    waiting_all = rounds.waiting_for(name, annotator)
    queue = [int(t) for r, t in zip(mine["recording_id"], mine["track_id"], strict=True) if r == recording_id]
    waiting = [t for r, t in waiting_all if r == recording_id]
    elsewhere: dict[int, int] = {}
    for r, _ in waiting_all:
        if r != recording_id:
            elsewhere[r] = elsewhere.get(r, 0) + 1
    return RoundWork(name, role, queue, waiting, elsewhere, double)


def decision_text(decision: RoundDecision | None) -> str:
    """One decision in words for the track's header: status, maneuver, event frame (its note goes
    beside the loop, :func:`notes_text`: in the header it pushed the loop below a laptop's fold)."""
    if decision is None:
        return "not decided"
    what = "excluded (rejected)" if decision.status == "rejected" else f"{decision.status} **{decision.maneuver}**"
    event = f" (event {decision.event_frame})" if decision.event_frame is not None else " (no event frame)"
    return f"{what}{event}"


def notes_text(decisions: dict[str, RoundDecision | None]) -> str:
    """The reviewers' notes, one line each (annotator -> decision), for beside the loop."""
    lines = [f"{escape_markdown(who)}'s note: “{escape_markdown(d.note)}”" for who, d in decisions.items() if d is not None and d.note]
    return "  \n".join(lines) if lines else "No notes from the reviewers."


def figure_text(value: Any) -> Any:
    """A table cell as people read it: at most three decimals, no trailing zeros, "–" for none."""
    if value is None or (isinstance(value, float) and value != value):
        return "–"
    if isinstance(value, float):
        return f"{value:.3f}".rstrip("0").rstrip(".")
    return value


def raters_confusion_figure(confusion: pd.DataFrame) -> dict[str, Any]:
    """Two raters' confusion matrix as a heat map (only the classes either used)."""
    used = [c for c in confusion.index if confusion.loc[c].sum() > 0 or confusion[c].sum() > 0]
    table = confusion.loc[used, used]
    return {
        "data": [
            {
                "type": "heatmap", "z": table.to_numpy().tolist(), "x": used, "y": used, "colorscale": "Blues",
                "text": table.to_numpy().tolist(), "texttemplate": "%{text}", "showscale": False,
                "hovertemplate": f"{confusion.index.name} %{{y}}, {confusion.columns.name} %{{x}}: %{{z}}<extra></extra>",
            }
        ],
        "layout": {
            "height": 280, "margin": {"l": 80, "r": 10, "t": 10, "b": 60},
            "xaxis": {"title": {"text": str(confusion.columns.name)}},
            "yaxis": {"title": {"text": str(confusion.index.name)}, "autorange": "reversed"},
        },
    }  # fmt: skip


def chosen_round(names: list[str]) -> str | None:
    """The round the Review tab works on (None: none), read before the Rounds tab draws its
    picker; a round made on the last run is chosen at once."""
    if st.session_state.get(_CREATED_KEY) in names:
        st.session_state[ROUND_KEY] = st.session_state.pop(_CREATED_KEY)
    chosen = st.session_state.get(ROUND_KEY)
    return chosen if chosen in names else None


def round_choice_ui(rounds: ReviewRounds, annotator: str) -> str | None:
    """The round to work on (none: the ordinary queue) and, for a chosen one, the role."""
    names = rounds.names()
    left, right = st.columns([1.2, 1])
    chosen = left.selectbox(
        "Work on review round",
        [None, *names],
        format_func=lambda n: "none (every track, as usual)" if n is None else n,
        key=ROUND_KEY,
        help="In a round, the Review tab's queue holds your round tracks; a double track shows you only your own decision.",
    )
    if chosen is not None:
        right.radio("As", list(ROLE_LABELS), format_func=ROLE_LABELS.get, key=ROLE_KEY, horizontal=True)
        if annotator and annotator not in rounds.get(chosen).annotators and st.session_state.get(ROLE_KEY) == ROLE_REVIEW:
            right.caption(f"{escape_markdown(annotator)} is not an annotator of this round: nothing to review, only to adjudicate.")
    return chosen


def create_round_ui(ctx: context.StudioContext, store: LabelStore) -> None:
    """The form that makes a round from the folder's recordings (the round is then the one worked on)."""
    show_flash("rv_round")
    with st.form("rv_round_form", clear_on_submit=False, border=True):
        st.markdown("**New review round**")
        top = st.columns([1.3, 2, 1])
        name = top[0].text_input("Name", key="rv_round_name", placeholder="e.g. pilot-1")
        keys = ctx.recordings["key"].tolist()
        chosen = top[1].multiselect("Recordings", keys, default=keys[:1], key="rv_round_recordings")
        tracks = top[2].number_input("Tracks (0: all)", 0, 100_000, 0, 1, key="rv_round_tracks")
        middle = st.columns([1, 2, 1.2])
        share = middle[0].slider("Reviewed twice (%)", 0, 100, 20, 5, key="rv_round_share")
        people = middle[1].text_input("Annotators (comma-separated)", key="rv_round_annotators", placeholder="ana, bo")
        adjudicator = middle[2].text_input("Adjudicator (optional)", key="rv_round_adjudicator", placeholder="anyone but the two")
        bottom = st.columns([1, 1, 2])
        tolerance = bottom[0].number_input("Event tolerance (s)", 0.0, 10.0, DEFAULT_TOLERANCE_S, 0.1, key="rv_round_tolerance")
        seed = bottom[1].number_input("Seed", 0, 1_000_000, 0, 1, key="rv_round_seed")
        submitted = st.form_submit_button("Create round", key="rv_round_create")
    if not submitted:
        return
    try:
        frame_rates: dict[int, float] = {}
        for key in chosen:
            source = ctx.find_source(key)
            recording = context.load_recording_cached(source, ctx.workspace)
            roadmap_path = ctx.roadmap_path(recording.location_id)
            if roadmap_path is None:
                raise IntentError(f"Recording {key} has no roadmap for location {recording.location_id}: draw one on the Roads page first.")
            sync_automatic_labels(store, context.labels_cached(source, recording, roadmap_path, ctx.workspace).labels)
            frame_rates[recording.recording_id] = recording.meta.frame_rate_hz
        if not frame_rates:
            raise IntentError("Choose the round's recordings first.")
        created = ReviewRounds(store).create(
            name, round_candidates(store, frame_rates), annotators=people.split(","), double_share=share / 100.0,
            created_by=ctx.annotator or "", max_tracks=int(tracks) or None, seed=int(seed), tolerance_s=float(tolerance),
            adjudicator=adjudicator,
        )  # fmt: skip
    except IntentError as error:
        st.error(escape_markdown(error))
        return
    made = ReviewRounds(store).tracks(created.name)
    flash(
        "rv_round",
        "success",
        f"Round {created.name}: {len(made)} tracks, {int(made['double'].sum())} reviewed twice, for {', '.join(created.annotators)}; "
        "it is the round you work on now.",
    )
    st.session_state[_CREATED_KEY] = created.name
    st.rerun()


def agreement_ui(rounds: ReviewRounds, name: str) -> None:
    """The round's progress, its agreement table and each annotator pair's heat map."""
    report = rounds.agreement(name)
    columns = st.columns(5)
    columns[0].metric("Tracks", report.tracks)
    columns[1].metric("Reviewed twice", f"{report.double_decided} / {report.double_tracks}", help="decided by both / drawn")
    columns[2].metric("Disagreements", report.disagreements)
    columns[3].metric("Adjudicated", report.adjudicated)
    columns[4].metric("Decisions waiting", report.decisions_waiting)
    table = report.summary_table()
    if table.empty:
        st.info("No decisions to compare yet.")
        return
    # A few rows: a plain table, whose figures are text (to read, copy and find).
    st.container(key="rv_round_agreement").table(table.set_index("comparison").map(figure_text))
    st.caption(
        "Cohen's kappa with its 95% interval (Cohen 1960); classes: the maneuvers and 'excluded' for a rejected track. "
        "Undefined (empty) where both used one and the same class only. Against automatic: each annotator's decisions "
        f"against the pipeline's labels. Classes: {', '.join(CATEGORIES)}."
    )
    for pair in report.pairs:
        st.markdown(f"**{escape_markdown(pair.raters[0])} against {escape_markdown(pair.raters[1])}** on {pair.kappa.n} tracks")
        st.plotly_chart(raters_confusion_figure(pair.confusion), key=f"rv_round_confusion_{'|'.join(pair.raters)}")
