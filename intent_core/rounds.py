"""Review rounds: a share of the tracks reviewed twice, blind; their agreement; adjudication.

A round names its tracks (the reviewable tracks of its recordings, or a reproducible draw of N of
them), the share reviewed twice (drawn reproducibly from the round's seed), its annotators and,
optionally, its adjudicator. Each track gets its reviewers: one annotator, or two for a double
track, in turn.

Every decision is a new row of ``round_decisions``; none is overwritten. An annotator's decision
on a track is their latest row of that role that no undo row names. Each one is audited in the
label store's audit table (field ``round:<name>``). The track's final label goes into the
store's labels table (so the labels CSV and training see it) through
:meth:`LabelStore.decide_in`, audited like any decision:

- a single track: its reviewer's decision;
- a double track: the agreed one once both reviewers decided and agree; where they disagree
  (maneuver, exclusion, or event frames more than the round's tolerance apart), it waits for the
  adjudicator, and the labels row keeps what it had;
- an adjudicated track: the adjudicator's decision, whatever the reviewers do later.

A reviewer of a double track sees only their own decision and note until both have decided.
"""

from __future__ import annotations

import json
import re
import uuid
from dataclasses import asdict, dataclass
from typing import Any, Final

import numpy as np
import pandas as pd

from intent_core.agreement import Kappa, cohen_kappa, confusion_table, event_difference_s
from intent_core.constants import EXCLUDED_NONE, MANEUVERS, STATUS_AUTO, STATUS_CORRECTED, STATUS_REJECTED
from intent_core.errors import IntentError
from intent_core.labelling.labels_csv import escape_spreadsheet_cells
from intent_core.store import UNSET, LabelStore, now_text, with_change, write_audit

ROLE_REVIEW: Final[str] = "review"
ROLE_ADJUDICATION: Final[str] = "adjudication"
ROLE_UNDO: Final[str] = "undo"
EXCLUDED_CATEGORY: Final[str] = "excluded"
"""A rejected track's class in the agreement tables (the exclusion decision)."""
CATEGORIES: Final[tuple[str, ...]] = (*MANEUVERS, EXCLUDED_CATEGORY)
DEFAULT_TOLERANCE_S: Final[float] = 0.5
"""Event frames further apart than this (seconds) are a disagreement."""
MAX_ROUND_NAME_CHARS: Final[int] = 80
_ROUND_NAME: Final[re.Pattern[str]] = re.compile(r"^[\w .:+-]+$")
DECISION_CSV_COLUMNS: Final[tuple[str, ...]] = (
    "round", "recordingId", "trackId", "annotator", "role", "maneuver", "eventFrame", "status", "note", "decidedAt", "undoes",
)  # fmt: skip
"""The per-decision CSV: every annotator's decision with its round and time; an undo row (role
``undo``) names the id (row number of round_decisions) of the decision it takes back in ``undoes``."""


def decisions_csv_text(decisions: pd.DataFrame) -> str:
    """The per-decision CSV (a :meth:`ReviewRounds.decisions_csv_table`), spreadsheet-safe like the labels CSV."""
    frame = decisions[list(DECISION_CSV_COLUMNS)].copy()
    for column in ("round", "annotator", "note"):
        frame[column] = escape_spreadsheet_cells(frame[column])
    return str(frame.to_csv(index=False, lineterminator="\r\n"))


def round_candidates(store: LabelStore, frame_rates_hz: dict[int, float]) -> pd.DataFrame:
    """Every track the store holds of the recordings in ``frame_rates_hz`` (id -> the recording's
    frame rate), as :meth:`ReviewRounds.create` takes them."""
    table = store.table()
    table = table[table["recording_id"].isin(list(frame_rates_hz))]
    return pd.DataFrame(
        {
            "recording_id": table["recording_id"].astype(int).to_numpy(),
            "track_id": table["track_id"].astype(int).to_numpy(),
            "frame_rate_hz": table["recording_id"].map(frame_rates_hz).astype(float).to_numpy(),
        }
    )


@dataclass(frozen=True)
class ReviewRound:
    """One round's settings, as stored."""

    name: str
    annotators: tuple[str, ...]
    double_share: float
    seed: int
    tolerance_s: float
    adjudicator: str
    created_at: str
    created_by: str


@dataclass(frozen=True)
class RoundDecision:
    """One annotator's effective decision on a track (their latest row not undone)."""

    recording_id: int
    track_id: int
    annotator: str
    role: str
    status: str
    maneuver: str
    event_frame: int | None
    note: str
    at: str
    id: int

    def values(self) -> dict[str, Any]:
        """What it decides, as :func:`~intent_core.store.with_change` and ``decide_in`` take it."""
        return {"status": self.status, "maneuver": self.maneuver, "event_frame": self.event_frame, "note": self.note}

    @property
    def category(self) -> str:
        """What agreement compares: the maneuver, or ``excluded`` for a rejected track."""
        return EXCLUDED_CATEGORY if self.status == STATUS_REJECTED else self.maneuver


def disagree(first: RoundDecision, second: RoundDecision, tolerance_frames: float) -> bool:
    """Whether two decisions on a track differ: maneuver or exclusion, or event frames more than
    ``tolerance_frames`` apart (or one with an event frame and one without)."""
    if first.category != second.category:
        return True
    if first.category == EXCLUDED_CATEGORY:
        return False
    if (first.event_frame is None) != (second.event_frame is None):
        return True
    return (
        first.event_frame is not None and second.event_frame is not None and abs(first.event_frame - second.event_frame) > tolerance_frames
    )


def merged(first: RoundDecision, second: RoundDecision) -> dict[str, Any]:
    """The agreed decision of two that do not disagree: the maneuver they share, the mean of their
    event frames (rounded), the status they share or else corrected, both notes."""
    frames = [f for f in (first.event_frame, second.event_frame) if f is not None]
    notes = [n for n in dict.fromkeys((first.note.strip(), second.note.strip())) if n]
    return {
        "status": first.status if first.status == second.status else STATUS_CORRECTED,
        "maneuver": first.maneuver,
        "event_frame": int(round(sum(frames) / len(frames))) if frames else None,
        "note": " | ".join(notes),
    }


class ReviewRounds:
    """The review rounds of one label store (its tables ``rounds``, ``round_tracks`` and
    ``round_decisions``)."""

    def __init__(self, store: LabelStore) -> None:
        self.store = store

    # Rounds -------------------------------------------------------------------------------

    def create(
        self,
        name: str,
        candidates: pd.DataFrame,
        *,
        annotators: list[str],
        double_share: float,
        created_by: str,
        max_tracks: int | None = None,
        seed: int = 0,
        tolerance_s: float = DEFAULT_TOLERANCE_S,
        adjudicator: str = "",
    ) -> ReviewRound:
        """A new round over ``candidates`` (columns recording_id, track_id, frame_rate_hz; tracks
        the store holds). Excluded tracks are left out; ``max_tracks`` draws that many of the rest,
        and ``double_share`` of those are reviewed twice, both drawn from ``seed``."""
        name = name.strip()
        people = list(dict.fromkeys(a.strip() for a in annotators if a.strip()))
        adjudicator = adjudicator.strip()
        if not name or len(name) > MAX_ROUND_NAME_CHARS or not _ROUND_NAME.match(name):
            raise IntentError(
                f"Round name {name[:MAX_ROUND_NAME_CHARS]!r} is not usable: give 1-{MAX_ROUND_NAME_CHARS} letters, digits, spaces or . : + - _."
            )
        if not 0.0 <= double_share <= 1.0:
            raise IntentError(f"The share of tracks reviewed twice must be between 0 and 1 (0-100%), got {double_share:g}.")
        if not people or (double_share > 0 and len(people) < 2):
            raise IntentError(
                f"A round with tracks reviewed twice needs two annotators or more, got {len(people)}: {', '.join(people) or 'none'}."
            )
        if tolerance_s < 0:
            raise IntentError(f"The event tolerance must be 0 s or more, got {tolerance_s:g} s.")
        known = self.store.table()
        known = known[known["excluded"] == EXCLUDED_NONE][["recording_id", "track_id"]]
        wanted = candidates[["recording_id", "track_id", "frame_rate_hz"]].astype({"recording_id": int, "track_id": int})
        pool = wanted.merge(known, on=["recording_id", "track_id"]).sort_values(["recording_id", "track_id"]).reset_index(drop=True)
        if pool.empty:
            raise IntentError(
                f"Round {name!r} has no tracks to review: none of the chosen recordings' vehicles is in the label store {self.store.path}."
            )
        rng = np.random.default_rng(seed)
        if max_tracks is not None:
            if max_tracks < 1:
                raise IntentError(f"A round needs one track or more, got {max_tracks}.")
            pool = pool.iloc[np.sort(rng.choice(len(pool), size=min(max_tracks, len(pool)), replace=False))].reset_index(drop=True)
        double = np.zeros(len(pool), dtype=bool)
        double[rng.choice(len(pool), size=int(round(double_share * len(pool))), replace=False)] = True
        reviewers, single_turn, double_turn = [], 0, 0
        for is_double in double:
            if is_double:
                reviewers.append([people[double_turn % len(people)], people[(double_turn + 1) % len(people)]])
                double_turn += 1
            else:
                reviewers.append([people[single_turn % len(people)]])
                single_turn += 1
        now = now_text()
        dataset = self.store.dataset
        with self.store.transaction() as connection:
            if connection.execute("SELECT 1 FROM rounds WHERE name=?", (name,)).fetchone():  # names are the store's, not a dataset's
                raise IntentError(f"A review round named {name!r} is already in the label store {self.store.path}: choose another name.")
            connection.execute(
                "INSERT INTO rounds (name, created_at, created_by, double_share, seed, tolerance_s, annotators, adjudicator, dataset)"
                " VALUES (?,?,?,?,?,?,?,?,?)",
                (
                    name,
                    now,
                    created_by.strip(),
                    float(double_share),
                    int(seed),
                    float(tolerance_s),
                    json.dumps(people),
                    adjudicator,
                    dataset,
                ),
            )
            connection.executemany(
                "INSERT INTO round_tracks (round, recording_id, track_id, reviewers, frame_rate_hz) VALUES (?,?,?,?,?)",
                [
                    (name, int(r.recording_id), int(r.track_id), json.dumps(who), float(r.frame_rate_hz))
                    for r, who in zip(pool.itertuples(index=False), reviewers, strict=True)
                ],
            )
        return self.get(name)

    def names(self) -> list[str]:
        """The rounds of this store's dataset, newest first."""
        with self.store.reading() as connection:
            rows = connection.execute("SELECT name FROM rounds WHERE dataset=? ORDER BY created_at DESC, rowid DESC", (self.store.dataset,))
            return [str(row["name"]) for row in rows]

    def get(self, name: str) -> ReviewRound:
        """The round named ``name``, or one sentence when this store has none of that name."""
        with self.store.reading() as connection:
            row = connection.execute("SELECT * FROM rounds WHERE name=? AND dataset=?", (name, self.store.dataset)).fetchone()
        if row is None:
            of = f" for {self.store.dataset}" if self.store.dataset else ""
            raise IntentError(f"There is no review round named {name!r} in the label store {self.store.path}{of}.")
        return ReviewRound(
            name=row["name"], annotators=tuple(json.loads(row["annotators"])), double_share=float(row["double_share"]),
            seed=int(row["seed"]), tolerance_s=float(row["tolerance_s"]), adjudicator=row["adjudicator"],
            created_at=row["created_at"], created_by=row["created_by"],
        )  # fmt: skip

    def tracks(self, name: str) -> pd.DataFrame:
        """The round's tracks: recording_id, track_id, reviewers (a list), double, frame_rate_hz."""
        self.get(name)
        with self.store.reading() as connection:
            frame = pd.read_sql_query(
                "SELECT recording_id, track_id, reviewers, frame_rate_hz FROM round_tracks WHERE round=? ORDER BY recording_id, track_id",
                connection,
                params=(name,),
            )
        frame["reviewers"] = [json.loads(text) for text in frame["reviewers"]]
        frame["double"] = frame["reviewers"].map(len) > 1
        return frame

    # Decisions ----------------------------------------------------------------------------

    def decision_rows(self, name: str | None = None, recording_ids: list[int] | None = None) -> pd.DataFrame:
        """Every row of round_decisions (of one round, or all; of some recordings, or all), oldest first."""
        clauses: list[str] = []
        params: list[str | int] = []
        if name is not None:
            clauses.append("round=?")
            params.append(name)
        if recording_ids is not None:
            clauses.append(f"recording_id IN ({','.join('?' * len(recording_ids))})")
            params.extend(int(r) for r in recording_ids)
        where = f" WHERE {' AND '.join(clauses)}" if clauses else ""
        with self.store.reading() as connection:
            frame = pd.read_sql_query(f"SELECT * FROM round_decisions{where} ORDER BY id", connection, params=params)
        frame["event_frame"] = frame["event_frame"].astype("Int64")
        return frame

    def decisions_csv_table(self, name: str | None = None, recording_ids: list[int] | None = None) -> pd.DataFrame:
        """The per-decision CSV (:data:`DECISION_CSV_COLUMNS`): every decision and undo, oldest first."""
        rows = self.decision_rows(name, recording_ids)
        return rows.rename(columns={"recording_id": "recordingId", "track_id": "trackId", "event_frame": "eventFrame", "at": "decidedAt"})[
            list(DECISION_CSV_COLUMNS)
        ].astype({"undoes": "Int64"})

    def effective(self, name: str) -> dict[tuple[int, int], dict[tuple[str, str], RoundDecision]]:
        """Per track: (annotator, role) -> their decision in force (the latest not undone)."""
        rows = self.decision_rows(name)
        undone = set(rows.loc[rows["role"] == ROLE_UNDO, "undoes"].dropna().astype(int))
        result: dict[tuple[int, int], dict[tuple[str, str], RoundDecision]] = {}
        for row in rows[(rows["role"] != ROLE_UNDO) & ~rows["id"].isin(undone)].itertuples(index=False):
            frame = None if pd.isna(row.event_frame) else int(row.event_frame)
            decision = RoundDecision(
                int(row.recording_id),
                int(row.track_id),
                row.annotator,
                row.role,
                row.status,
                row.maneuver,
                frame,
                row.note,
                row.at,
                int(row.id),
            )
            result.setdefault((int(row.recording_id), int(row.track_id)), {})[(row.annotator, row.role)] = decision
        return result

    def waiting_for(self, name: str, annotator: str, recording_id: int | None = None) -> list[tuple[int, int]]:
        """The round's tracks assigned to ``annotator`` that they have not decided yet."""
        return _waiting(self.tracks(name), self.effective(name), annotator, recording_id)

    def own_decision(self, name: str, recording_id: int, track_id: int, annotator: str) -> RoundDecision | None:
        """``annotator``'s own review decision on the track, the only one they see while blind."""
        return self.effective(name).get((recording_id, track_id), {}).get((annotator, ROLE_REVIEW))

    def decide(
        self,
        name: str,
        recording_id: int,
        track_id: int,
        annotator: str,
        *,
        role: str = ROLE_REVIEW,
        status: str | None = None,
        maneuver: str | None = None,
        event_frame: object = UNSET,
        note: str | None = None,
    ) -> RoundDecision:
        """A reviewer's decision on one of their round tracks (the Review page's keys and buttons,
        as :meth:`LabelStore.decide` takes them), or with ``role`` adjudication the adjudicator's
        on a track its two reviewers disagree on; then the track's final label."""
        if role not in (ROLE_REVIEW, ROLE_ADJUDICATION):
            raise ValueError(f"role must be {ROLE_REVIEW} or {ROLE_ADJUDICATION}, got {role!r}")
        return self._record(name, recording_id, track_id, annotator.strip(), role, status, maneuver, event_frame, note)

    def _record(
        self,
        name: str,
        recording_id: int,
        track_id: int,
        annotator: str,
        role: str,
        status: str | None,
        maneuver: str | None,
        event_frame: object,
        note: str | None,
    ) -> RoundDecision:
        if not annotator:
            raise IntentError("Enter your annotator name in the sidebar first: every decision is stored with it.")
        review_round = self.get(name)
        reviewers, tolerance_frames = self._round_track(review_round, recording_id, track_id)
        if role == ROLE_REVIEW and annotator not in reviewers:
            raise IntentError(
                f"Track {track_id} of recording {recording_id:02d} is not yours to review in round {name!r}: "
                f"its reviewer{'s are' if len(reviewers) > 1 else ' is'} {' and '.join(reviewers)}."
            )
        now = now_text()
        # The decisions are read under the write lock: two reviewers deciding one track at the same
        # moment each see the other's, so one of them writes the final label.
        with self.store.transaction() as connection:
            effective = self.effective(name).get((recording_id, track_id), {})
            if role == ROLE_ADJUDICATION:
                self._check_adjudicator(review_round, recording_id, track_id, annotator, reviewers, tolerance_frames, effective)
            label = self.store.row_in(connection, recording_id, track_id)
            new = _next_decision(
                effective.get((annotator, role)), label, status=status, maneuver=maneuver, event_frame=event_frame, note=note,
                where=f"Track {track_id} of recording {recording_id:02d}", round_name=name,
            )  # fmt: skip
            own = effective.get((annotator, role))
            if own is not None and {key: new[key] for key in own.values()} == own.values():
                # The decision in force again (a key or click the browser delivered twice): a
                # second row would count twice in the round's decisions and change nothing.
                return own
            decision_id = _append(
                connection, self.store.dataset, name, (recording_id, track_id), annotator, role, now, new, audit_new={"role": role, **new}
            )
            effective[(annotator, role)] = RoundDecision(
                recording_id, track_id, annotator, role, new["status"], new["maneuver"], new["event_frame"], new["note"], now, decision_id
            )
            self._write_final(connection, recording_id, track_id, reviewers, tolerance_frames, effective, now)
        return effective[(annotator, role)]

    def undo_last(self, name: str, annotator: str) -> RoundDecision | None:
        """Take back ``annotator``'s most recent decision in force in the round (an undo row names
        it; nothing is deleted), then the track's final label again. None when there is none."""
        annotator = annotator.strip()
        review_round = self.get(name)
        now = now_text()
        with self.store.transaction() as connection:
            decisions = self.effective(name)
            mine = [(key, d) for key, by in decisions.items() for (who, _), d in by.items() if who == annotator]
            if not mine:
                return None
            (recording_id, track_id), last = max(mine, key=lambda item: item[1].id)
            _append(
                connection, self.store.dataset, name, (recording_id, track_id), annotator, ROLE_UNDO, now, {"status": "", "maneuver": "", "event_frame": None, "note": ""},
                undoes=last.id, audit_old={"role": last.role, "id": last.id}, audit_new={"role": ROLE_UNDO},
            )  # fmt: skip
            effective = dict(decisions[(recording_id, track_id)])
            del effective[(annotator, last.role)]
            reviewers, tolerance_frames = self._round_track(review_round, recording_id, track_id)
            self._write_final(connection, recording_id, track_id, reviewers, tolerance_frames, effective, now)
        return last

    def _round_track(self, review_round: ReviewRound, recording_id: int, track_id: int) -> tuple[list[str], float]:
        """A round track's reviewers and the round's event tolerance in the track's frames."""
        with self.store.reading() as connection:
            row = connection.execute(
                "SELECT reviewers, frame_rate_hz FROM round_tracks WHERE round=? AND recording_id=? AND track_id=?",
                (review_round.name, recording_id, track_id),
            ).fetchone()
        if row is None:
            raise IntentError(f"Track {track_id} of recording {recording_id:02d} is not in review round {review_round.name!r}.")
        return list(json.loads(row["reviewers"])), review_round.tolerance_s * float(row["frame_rate_hz"])

    def _check_adjudicator(
        self,
        review_round: ReviewRound,
        recording_id: int,
        track_id: int,
        annotator: str,
        reviewers: list[str],
        tolerance_frames: float,
        effective: dict[tuple[str, str], RoundDecision],
    ) -> None:
        where = f"track {track_id} of recording {recording_id:02d} in round {review_round.name!r}"
        if review_round.adjudicator and annotator != review_round.adjudicator:
            raise IntentError(f"Only the round's adjudicator, {review_round.adjudicator}, decides {where}.")
        if annotator in reviewers:
            raise IntentError(f"{annotator} reviewed {where}: an adjudicator is someone else.")
        first, second = (effective.get((who, ROLE_REVIEW)) for who in [*reviewers, ""][:2])
        if len(reviewers) < 2 or first is None or second is None or not disagree(first, second, tolerance_frames):
            raise IntentError(f"There is nothing to adjudicate on {where}: it is not a double track whose two reviewers disagree.")

    def _write_final(
        self,
        connection: Any,
        recording_id: int,
        track_id: int,
        reviewers: list[str],
        tolerance_frames: float,
        effective: dict[tuple[str, str], RoundDecision],
        now: str,
    ) -> None:
        """The track's final label into the labels table (inside the caller's transaction)."""
        adjudicated = [d for (who, role), d in effective.items() if role == ROLE_ADJUDICATION]
        reviews = [effective.get((who, ROLE_REVIEW)) for who in reviewers]
        final: dict[str, Any] | None
        if adjudicated:
            last = max(adjudicated, key=lambda d: d.id)
            final, by = last.values(), last.annotator
        elif len(reviews) == 1 and reviews[0] is not None:
            only = reviews[0]
            final, by = only.values(), only.annotator
        elif len(reviews) == 2 and reviews[0] is not None and reviews[1] is not None:
            if disagree(reviews[0], reviews[1], tolerance_frames):
                return  # the adjudicator's to decide: the labels row keeps what it had
            final, by = merged(reviews[0], reviews[1]), " & ".join(sorted(reviewers))
        elif len(reviews) == 1:
            current = self.store.row_in(connection, recording_id, track_id)  # the only decision was undone: automatic again
            final = {
                "status": STATUS_AUTO,
                "maneuver": current["auto_maneuver"],
                "event_frame": current["auto_event_frame"],
                "note": current["note"],
            }
            by = reviewers[0]
        else:
            return  # a double track with one decision: nothing is final yet
        current = self.store.row_in(connection, recording_id, track_id)
        self.store.decide_in(
            connection, recording_id, track_id, current["version"], by, now,
            status=final["status"], maneuver=final["maneuver"], event_frame=final["event_frame"], note=final["note"],
        )  # fmt: skip

    # Adjudication and agreement ------------------------------------------------------------

    def pairs(self, name: str) -> pd.DataFrame:
        """The round's double tracks with both decisions in force, side by side: recording_id,
        track_id, first, second (the two reviewers, in name order), first_decision, second_decision
        (RoundDecision or None), disagree, adjudication (RoundDecision or None), frame_rate_hz."""
        return _pairs(self.get(name), self.tracks(name), self.effective(name))

    def adjudication_queue(self, name: str, adjudicator: str | None = None, recording_id: int | None = None) -> pd.DataFrame:
        """The double tracks whose reviewers disagree and that no one has adjudicated yet (those
        ``adjudicator`` may decide: not their own tracks)."""
        pairs = self.pairs(name)
        queue = pairs[pairs["disagree"] & pairs["adjudication"].isna()]
        if adjudicator is not None:
            queue = queue[(queue["first"] != adjudicator) & (queue["second"] != adjudicator)]
        if recording_id is not None:
            queue = queue[queue["recording_id"] == recording_id]
        return queue.reset_index(drop=True)

    def agreement(self, name: str) -> RoundAgreement:
        """The round's agreement: per annotator pair on the double tracks both decided, and per
        annotator against the automatic labels on every track they decided."""
        review_round = self.get(name)
        tracks = self.tracks(name)
        decided = self.effective(name)
        pairs = _pairs(review_round, tracks, decided)
        both = pairs[pairs["first_decision"].notna() & pairs["second_decision"].notna()]
        pair_reports = []
        for (first, second), group in both.groupby(["first", "second"], sort=True):
            a, b = list(group["first_decision"]), list(group["second_decision"])
            pair_reports.append(
                _rater_report(
                    (str(first), str(second)),
                    np.array([d.category for d in a], dtype=object),
                    np.array([d.category for d in b], dtype=object),
                    np.array([np.nan if d.event_frame is None else d.event_frame for d in a], dtype=float),
                    np.array([np.nan if d.event_frame is None else d.event_frame for d in b], dtype=float),
                    group["frame_rate_hz"].to_numpy(dtype=float),
                )
            )
        labels = self.store.table().set_index(["recording_id", "track_id"])
        rate = {
            (int(r), int(t)): float(f) for r, t, f in zip(tracks["recording_id"], tracks["track_id"], tracks["frame_rate_hz"], strict=True)
        }
        automatic_reports = []
        for person in review_round.annotators:
            mine = [(key, by[(person, ROLE_REVIEW)]) for key, by in sorted(decided.items()) if (person, ROLE_REVIEW) in by]
            if not mine:
                continue
            auto = [labels.loc[key] for key, _ in mine]
            automatic_reports.append(
                _rater_report(
                    (person, "automatic"),
                    np.array([d.category for _, d in mine], dtype=object),
                    np.array([row["auto_maneuver"] for row in auto], dtype=object),
                    np.array([np.nan if d.event_frame is None else d.event_frame for _, d in mine], dtype=float),
                    np.array([np.nan if pd.isna(row["auto_event_frame"]) else row["auto_event_frame"] for row in auto], dtype=float),
                    np.array([rate[key] for key, _ in mine], dtype=float),
                )
            )
        waiting = sum(len(_waiting(tracks, decided, person, None)) for person in review_round.annotators)
        return RoundAgreement(
            round=name,
            tracks=len(tracks),
            double_tracks=int(tracks["double"].sum()),
            double_decided=len(both),
            disagreements=int(pairs["disagree"].sum()),
            adjudicated=int(pairs["adjudication"].notna().sum()),
            decisions_waiting=waiting,
            pairs=pair_reports,
            automatic=automatic_reports,
        )

    def double_checked(self, recording_ids: list[int]) -> dict[str, Any]:
        """For a model's provenance: how many tracks of ``recording_ids`` two annotators decided
        (in any round), and each such round's kappa."""
        checked: set[tuple[int, int]] = set()
        kappas: dict[str, float | None] = {}
        for name in self.names():
            pairs = self.pairs(name)
            pairs = pairs[pairs["recording_id"].isin(recording_ids) & pairs["first_decision"].notna() & pairs["second_decision"].notna()]
            if pairs.empty:
                continue
            checked |= set(zip(pairs["recording_id"].astype(int), pairs["track_id"].astype(int), strict=True))
            report = self.agreement(name)
            kappas[name] = report.pairs[0].kappa.kappa if len(report.pairs) == 1 and not np.isnan(report.pairs[0].kappa.kappa) else None
        return {"tracks": len(checked), "rounds": kappas}


def _waiting(
    tracks: pd.DataFrame, decided: dict[tuple[int, int], dict[tuple[str, str], RoundDecision]], annotator: str, recording_id: int | None
) -> list[tuple[int, int]]:
    """:meth:`ReviewRounds.waiting_for` over a round's tracks and decisions already read."""
    return [
        (int(t.recording_id), int(t.track_id))
        for t in tracks.itertuples(index=False)
        if annotator in t.reviewers
        and (recording_id is None or t.recording_id == recording_id)
        and (annotator, ROLE_REVIEW) not in decided.get((int(t.recording_id), int(t.track_id)), {})
    ]


def _pairs(
    review_round: ReviewRound, tracks: pd.DataFrame, decided: dict[tuple[int, int], dict[tuple[str, str], RoundDecision]]
) -> pd.DataFrame:
    """:meth:`ReviewRounds.pairs` over a round's tracks and decisions already read."""
    rows = []
    for t in tracks[tracks["double"]].itertuples(index=False):
        by = decided.get((int(t.recording_id), int(t.track_id)), {})
        names = sorted(t.reviewers)  # one pair of people is one pair, whoever was assigned first
        first, second = by.get((names[0], ROLE_REVIEW)), by.get((names[1], ROLE_REVIEW))
        adjudications = [d for (who, role), d in by.items() if role == ROLE_ADJUDICATION]
        rows.append(
            {
                "recording_id": int(t.recording_id), "track_id": int(t.track_id),
                "first": names[0], "second": names[1],
                "first_decision": first, "second_decision": second,
                "disagree": first is not None and second is not None and disagree(first, second, review_round.tolerance_s * t.frame_rate_hz),
                "adjudication": max(adjudications, key=lambda d: d.id) if adjudications else None,
                "frame_rate_hz": float(t.frame_rate_hz),
            }
        )  # fmt: skip
    return pd.DataFrame(
        rows,
        columns=[
            "recording_id",
            "track_id",
            "first",
            "second",
            "first_decision",
            "second_decision",
            "disagree",
            "adjudication",
            "frame_rate_hz",
        ],
    )


def _append(
    connection: Any,
    dataset: str,
    name: str,
    key: tuple[int, int],
    annotator: str,
    role: str,
    now: str,
    values: dict[str, Any],
    *,
    audit_new: dict[str, Any],
    undoes: int | None = None,
    audit_old: dict[str, Any] | None = None,
) -> int:
    """The one way a row joins round_decisions (never changed after), with its audit row; its id."""
    cursor = connection.execute(
        "INSERT INTO round_decisions (round, recording_id, track_id, annotator, role, status, maneuver, event_frame, note, at, undoes)"
        " VALUES (?,?,?,?,?,?,?,?,?,?,?)",
        (name, *key, annotator, role, values["status"], values["maneuver"], values["event_frame"], values["note"], now, undoes),
    )
    decision_id = int(cursor.lastrowid or 0)
    write_audit(
        connection, uuid.uuid4().hex, key, now, annotator, f"round:{name}",
        None if audit_old is None else json.dumps(audit_old), json.dumps({**audit_new, "id": decision_id}), dataset=dataset,
    )  # fmt: skip
    return decision_id


def _next_decision(
    own: RoundDecision | None,
    label: dict[str, Any],
    *,
    status: str | None,
    maneuver: str | None,
    event_frame: object,
    note: str | None,
    where: str,
    round_name: str,
) -> dict[str, Any]:
    """A reviewer's new decision: their decision in force (else the automatic label of ``label``,
    the store's row) with the change applied, as :meth:`LabelStore.decide` reads a change."""
    base = (
        own.values()
        if own is not None
        else {"status": STATUS_AUTO, "maneuver": label["auto_maneuver"], "event_frame": label["auto_event_frame"], "note": ""}
    )
    if maneuver is not None and maneuver not in MANEUVERS:
        raise ValueError(f"maneuver must be one of {', '.join(MANEUVERS)}, got {maneuver!r}")
    new = with_change(base, status=status, maneuver=maneuver, event_frame=event_frame, note=note)
    if new["status"] == STATUS_AUTO:
        raise IntentError(
            f"{where} has no decision of yours in round {round_name!r} yet: accept, correct or reject it first, then add the note."
        )
    return new


@dataclass(frozen=True)
class RaterReport:
    """Two raters on the same tracks: kappa, percent agreement, per-class kappa (one class
    against the rest), the confusion matrix and the event frames' difference."""

    raters: tuple[str, str]
    kappa: Kappa
    per_class: dict[str, Kappa]
    confusion: pd.DataFrame
    event_difference: dict[str, float | int]

    def as_dict(self) -> dict[str, Any]:
        """The report as JSON values (undefined figures null)."""
        return {
            "raters": list(self.raters),
            "n": self.kappa.n,
            "percent_agreement": _finite(100.0 * self.kappa.observed),
            "kappa": _finite(self.kappa.kappa),
            "kappa_ci95": [_finite(self.kappa.low), _finite(self.kappa.high)],
            "per_class_kappa": {k: _finite(v.kappa) for k, v in self.per_class.items()},
            "confusion": {"labels": list(self.confusion.index), "counts": self.confusion.to_numpy().tolist()},
            "event_difference_s": {k: _finite(v) for k, v in self.event_difference.items()},
        }


@dataclass(frozen=True)
class RoundAgreement:
    """What ``agreement`` reports for one round (the Review page's tab and the CLI's)."""

    round: str
    tracks: int
    double_tracks: int
    double_decided: int
    disagreements: int
    adjudicated: int
    decisions_waiting: int
    pairs: list[RaterReport]
    automatic: list[RaterReport]

    def as_dict(self) -> dict[str, Any]:
        """The report as JSON values (the CLI's ``agreement --json``)."""
        fields = {k: v for k, v in asdict(self).items() if k not in ("pairs", "automatic")}
        return {**fields, "pairs": [p.as_dict() for p in self.pairs], "automatic": [p.as_dict() for p in self.automatic]}

    def summary_table(self) -> pd.DataFrame:
        """One row per rater pair (annotators, then each against the automatic labels)."""
        rows = []
        for kind, reports in (("double review", self.pairs), ("against automatic", self.automatic)):
            for report in reports:
                rows.append(
                    {
                        "comparison": kind, "raters": " vs ".join(report.raters), "tracks": report.kappa.n,
                        "agreement %": round(100.0 * report.kappa.observed, 1) if report.kappa.n else None,
                        "kappa": _rounded(report.kappa.kappa), "kappa 95% low": _rounded(report.kappa.low),
                        "kappa 95% high": _rounded(report.kappa.high),
                        "event diff median (s)": _rounded(report.event_difference["median_s"]),
                        "event diff p90 (s)": _rounded(report.event_difference["p90_s"]),
                    }
                )  # fmt: skip
        return pd.DataFrame(rows)


def _rater_report(
    raters: tuple[str, str], first: np.ndarray, second: np.ndarray, first_frames: np.ndarray, second_frames: np.ndarray, rate_hz: np.ndarray
) -> RaterReport:
    present = [c for c in CATEGORIES if c in set(first.tolist()) | set(second.tolist())]
    return RaterReport(
        raters=raters,
        kappa=cohen_kappa(first, second),
        per_class={c: cohen_kappa(first == c, second == c) for c in present},
        confusion=confusion_table(first, second, list(CATEGORIES), raters),
        event_difference=event_difference_s(first_frames, second_frames, rate_hz),
    )


def _finite(value: float | int) -> float | int | None:
    """JSON has no NaN: an undefined figure is null."""
    return None if isinstance(value, float) and not np.isfinite(value) else value


def _rounded(value: float) -> float | None:
    return None if not np.isfinite(value) else round(float(value), 3)
