"""Review rounds: the draw, blind double review, the final label, adjudication, agreement, undo."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sklearn.metrics import cohen_kappa_score

from intent_core.errors import IntentError
from intent_core.labelling.labels_csv import LABEL_COLUMNS
from intent_core.rounds import ReviewRounds
from intent_core.store import SCHEMA_VERSION, LabelStore

AUTO = ["straight", "left", "right"]


def _labels(recording_id: int, tracks: int, excluded: tuple[int, ...] = ()) -> pd.DataFrame:
    rows = []
    for track in range(tracks):
        maneuver = AUTO[track % 3]
        rows.append(
            {
                "recordingId": recording_id, "trackId": track, "class": "car",
                "excluded": "pedestrian" if track in excluded else "", "entryRoad": "S_in", "exitRoad": "N_out",
                "maneuver": maneuver, "eventFrame": 100 + track, "autoManeuver": maneuver, "autoEventFrame": 100 + track,
                "status": "auto", "annotator": "", "updatedAt": "", "note": "",
            }
        )  # fmt: skip
    return pd.DataFrame(rows)[list(LABEL_COLUMNS)].astype({"eventFrame": "Int64", "autoEventFrame": "Int64"})


@pytest.fixture()
def store(tmp_path: Path) -> LabelStore:
    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(pd.concat([_labels(7, 30, excluded=(0, 1, 2)), _labels(8, 10)], ignore_index=True))
    return store


def _candidates(*recordings: int) -> pd.DataFrame:
    tracks = {7: 30, 8: 10}
    return pd.DataFrame([(r, t, 25.0) for r in recordings for t in range(tracks[r])], columns=["recording_id", "track_id", "frame_rate_hz"])


def test_the_draw_is_reproducible_leaves_excluded_tracks_out_and_shares_the_work(store: LabelStore) -> None:
    rounds = ReviewRounds(store)
    one = rounds.create("r1", _candidates(7, 8), annotators=["ana", "bo"], double_share=0.25, created_by="ana", max_tracks=20, seed=4)
    again = ReviewRounds(LabelStore(store.path.with_name("other.sqlite")))
    again.store.import_auto(store.labels())
    two = again.create("r1", _candidates(7, 8), annotators=["ana", "bo"], double_share=0.25, created_by="x", max_tracks=20, seed=4)
    first, second = rounds.tracks(one.name), again.tracks(two.name)
    pd.testing.assert_frame_equal(first, second)
    assert len(first) == 20 and int(first["double"].sum()) == 5
    assert not set(zip(first["recording_id"], first["track_id"], strict=True)) & {(7, 0), (7, 1), (7, 2)}, (
        "excluded tracks are not reviewed"
    )
    assert all(sorted(who) == ["ana", "bo"] for who in first.loc[first["double"], "reviewers"])
    singles = [who[0] for who in first.loc[~first["double"], "reviewers"]]
    assert sorted(singles.count(p) for p in ("ana", "bo")) == [7, 8], "single tracks alternate between the annotators"
    assert len(rounds.waiting_for("r1", "ana")) + len(rounds.waiting_for("r1", "bo")) == 25
    other_seed = ReviewRounds(store).create(
        "r2", _candidates(7, 8), annotators=["ana", "bo"], double_share=0.25, created_by="ana", max_tracks=20, seed=5
    )
    assert not rounds.tracks(other_seed.name)[["recording_id", "track_id"]].equals(first[["recording_id", "track_id"]])


@pytest.mark.parametrize(
    ("name", "kwargs", "message"),
    [
        ("", {}, "Round name '' is not usable"),
        ("a/b", {}, "is not usable"),
        ("ok", {"annotators": ["ana"]}, "needs two annotators or more, got 1: ana"),
        ("ok", {"double_share": 1.5}, "between 0 and 1"),
        ("ok", {"max_tracks": 0}, "one track or more"),
    ],
)
def test_a_round_that_cannot_be_made_gets_one_sentence(store: LabelStore, name: str, kwargs: dict, message: str) -> None:
    settings = {"annotators": ["ana", "bo"], "double_share": 0.2, "created_by": "ana", **kwargs}
    with pytest.raises(IntentError, match=message):
        ReviewRounds(store).create(name, _candidates(7), **settings)
    ReviewRounds(store).create("taken", _candidates(7), annotators=["ana", "bo"], double_share=0.2, created_by="ana")
    with pytest.raises(IntentError, match="already in the label store"):
        ReviewRounds(store).create("taken", _candidates(7), annotators=["ana", "bo"], double_share=0.2, created_by="ana")


def _round(store: LabelStore, share: float = 0.25, adjudicator: str = "cy") -> tuple[ReviewRounds, pd.DataFrame]:
    rounds = ReviewRounds(store)
    rounds.create(
        "r", _candidates(7, 8), annotators=["ana", "bo"], double_share=share, created_by="ana", max_tracks=20, adjudicator=adjudicator
    )
    return rounds, rounds.tracks("r")


def test_blind_double_review_agreement_and_adjudication_give_the_final_labels(store: LabelStore) -> None:
    rounds, tracks = _round(store)
    doubles = tracks[tracks["double"]]
    (r0, t0), (r1, t1), (r2, t2) = [(int(r), int(t)) for r, t in zip(doubles["recording_id"][:3], doubles["track_id"][:3], strict=True)]
    auto = store.labels().set_index(["recordingId", "trackId"])
    # ana decides first: bo sees nothing of it, and the labels row is not touched yet.
    rounds.decide("r", r0, t0, "ana", maneuver="u_turn", note="ana thinks u-turn")
    assert rounds.own_decision("r", r0, t0, "bo") is None
    assert rounds.own_decision("r", r0, t0, "ana").maneuver == "u_turn"
    assert store.get(r0, t0).values["status"] == "auto", "one decision of two is not final"
    with pytest.raises(IntentError, match="not yours to review"):
        rounds.decide(
            "r",
            *next(
                (int(r), int(t))
                for r, t, who in zip(tracks["recording_id"], tracks["track_id"], tracks["reviewers"], strict=True)
                if who == ["ana"]
            ),
            "bo",
            status="accepted",
        )
    # bo disagrees on the first; both accept the second, with event frames 0.4 s apart (within 0.5 s).
    rounds.decide("r", r0, t0, "bo", status="accepted")
    rounds.decide("r", r1, t1, "ana", status="accepted", maneuver=auto.loc[(r1, t1), "autoManeuver"], event_frame=200)
    rounds.decide("r", r1, t1, "bo", status="accepted", maneuver=auto.loc[(r1, t1), "autoManeuver"], event_frame=210)
    # and the third: event frames 1.2 s apart is a disagreement too.
    rounds.decide("r", r2, t2, "ana", event_frame=100)
    rounds.decide("r", r2, t2, "bo", event_frame=130)
    agreed = store.get(r1, t1).values
    assert (agreed["maneuver"], agreed["event_frame"], agreed["status"], agreed["annotator"]) == (
        auto.loc[(r1, t1), "autoManeuver"],
        205,
        "accepted",
        "ana & bo",
    )
    assert store.get(r0, t0).values["status"] == "auto", "a disagreement waits for the adjudicator"
    queue = rounds.adjudication_queue("r", "cy")
    assert [(int(r), int(t)) for r, t in zip(queue["recording_id"], queue["track_id"], strict=True)] == [(r0, t0), (r2, t2)]
    both = {queue.loc[0, "first_decision"].note, queue.loc[0, "second_decision"].note}
    assert both == {"ana thinks u-turn", ""}, "the adjudicator sees both decisions and notes"
    with pytest.raises(IntentError, match="Only the round's adjudicator, cy"):
        rounds.decide("r", r0, t0, "dee", role="adjudication", maneuver="left")
    with pytest.raises(IntentError, match="nothing to adjudicate"):
        rounds.decide("r", r1, t1, "cy", role="adjudication", maneuver="left")
    rounds.decide("r", r0, t0, "cy", role="adjudication", maneuver="right", note="right, looking at the exit")
    final = store.get(r0, t0).values
    assert (final["maneuver"], final["status"], final["annotator"], final["note"]) == (
        "right",
        "corrected",
        "cy",
        "right, looking at the exit",
    )
    rounds.decide("r", r0, t0, "ana", status="accepted")  # a later review does not move an adjudicated label
    assert store.get(r0, t0).values["maneuver"] == "right"
    assert len(rounds.adjudication_queue("r")) == 1

    report = rounds.agreement("r")
    assert (report.tracks, report.double_tracks, report.double_decided, report.disagreements, report.adjudicated) == (20, 5, 3, 2, 1)
    (pair,) = report.pairs
    a = [rounds.own_decision("r", r, t, "ana").category for r, t in ((r0, t0), (r1, t1), (r2, t2))]
    b = [rounds.own_decision("r", r, t, "bo").category for r, t in ((r0, t0), (r1, t1), (r2, t2))]
    assert pair.kappa.n == 3 and pair.kappa.kappa == pytest.approx(cohen_kappa_score(a, b))
    assert pair.event_difference["n"] == 3 and pair.event_difference["median_s"] == pytest.approx(0.4)
    assert int(pair.confusion.to_numpy().sum()) == 3
    json.dumps(report.as_dict())  # JSON, no NaN
    # The audit holds every step: 7 reviews, 1 adjudication, and the final labels written.
    audit = store.audit()
    steps = audit[audit["field"] == "round:r"]
    assert len(steps) == 8 and set(steps["annotator"]) == {"ana", "bo", "cy"}
    assert set(audit.loc[(audit["track_id"] == t0) & (audit["recording_id"] == r0) & (audit["field"] == "maneuver"), "new"]) == {"right"}


def test_single_tracks_are_final_at_once_and_undo_takes_a_decision_back(store: LabelStore) -> None:
    rounds, tracks = _round(store, share=0.0)
    (r, t), (r_next, t_next) = [(int(a), int(b)) for a, b in zip(tracks["recording_id"][:2], tracks["track_id"][:2], strict=True)]
    reviewer = tracks["reviewers"][0][0]
    rounds.decide("r", r, t, reviewer, maneuver="u_turn")
    assert store.get(r, t).values["maneuver"] == "u_turn" and store.get(r, t).values["annotator"] == reviewer
    assert (r, t) not in rounds.waiting_for("r", reviewer)
    undone = rounds.undo_last("r", reviewer)
    assert undone.maneuver == "u_turn"
    assert store.get(r, t).values["status"] == "auto" and (r, t) in rounds.waiting_for("r", reviewer)
    assert rounds.undo_last("r", reviewer) is None, "nothing left to undo"
    rows = rounds.decision_rows("r")
    assert list(rows["role"]) == ["review", "undo"] and int(rows["undoes"].iloc[1]) == int(rows["id"].iloc[0]), "nothing is deleted"
    csv = rounds.decisions_csv_table("r")
    assert list(csv.columns)[:4] == ["round", "recordingId", "trackId", "annotator"] and len(csv) == 2
    with pytest.raises(IntentError, match="no decision of yours"):
        rounds.decide("r", r_next, t_next, tracks["reviewers"][1][0], note="only a note")


def test_the_decision_in_force_made_again_adds_no_row(store: LabelStore) -> None:
    """A key press delivered twice recorded two identical decisions, and the round's decisions
    export counted 28 rows for 27 decisions."""
    rounds, tracks = _round(store, share=0.0)
    r, t = int(tracks["recording_id"][0]), int(tracks["track_id"][0])
    reviewer = tracks["reviewers"][0][0]
    first = rounds.decide("r", r, t, reviewer, status="accepted")
    again = rounds.decide("r", r, t, reviewer, status="accepted")
    assert again == first and len(rounds.decision_rows("r")) == 1
    changed = rounds.decide("r", r, t, reviewer, maneuver="u_turn")
    assert changed.maneuver == "u_turn" and len(rounds.decision_rows("r")) == 2
    rounds.decide("r", r, t, reviewer, status="accepted", maneuver=first.maneuver)  # back to the first: a new decision
    assert len(rounds.decision_rows("r")) == 3
    assert store.get(r, t).values["maneuver"] == first.maneuver


def test_agreement_against_the_automatic_labels_and_provenance_counts(store: LabelStore) -> None:
    rounds, tracks = _round(store, share=1.0)
    auto = store.labels().set_index(["recordingId", "trackId"])
    keys = [(int(r), int(t)) for r, t in zip(tracks["recording_id"], tracks["track_id"], strict=True)]
    for index, (r, t) in enumerate(keys):
        for person in tracks["reviewers"][index]:
            # ana accepts everything; bo calls every fourth track left.
            chosen = "left" if person == "bo" and index % 4 == 0 else auto.loc[(r, t), "autoManeuver"]
            rounds.decide("r", r, t, person, maneuver=chosen, status="accepted" if chosen == auto.loc[(r, t), "autoManeuver"] else None)
    report = rounds.agreement("r")
    automatic = {rep.raters[0]: rep for rep in report.automatic}
    assert automatic["ana"].kappa.kappa == pytest.approx(1.0)
    bo = [("left" if i % 4 == 0 else auto.loc[k, "autoManeuver"]) for i, k in enumerate(keys)]
    assert automatic["bo"].kappa.kappa == pytest.approx(cohen_kappa_score(bo, [auto.loc[k, "autoManeuver"] for k in keys]))
    provenance = rounds.double_checked([7])
    assert provenance["tracks"] == sum(1 for r, _ in keys if r == 7)
    assert provenance["rounds"]["r"] == pytest.approx(report.pairs[0].kappa.kappa)
    assert rounds.double_checked([99]) == {"tracks": 0, "rounds": {}}


OLD_SCHEMA = """
CREATE TABLE labels (
    recording_id INTEGER NOT NULL, track_id INTEGER NOT NULL, class TEXT NOT NULL DEFAULT '',
    excluded TEXT NOT NULL DEFAULT '', entry_road TEXT NOT NULL DEFAULT '', exit_road TEXT NOT NULL DEFAULT '',
    maneuver TEXT NOT NULL DEFAULT '', event_frame INTEGER, auto_maneuver TEXT NOT NULL DEFAULT '', auto_event_frame INTEGER,
    status TEXT NOT NULL DEFAULT 'auto', annotator TEXT NOT NULL DEFAULT '', updated_at TEXT NOT NULL DEFAULT '',
    note TEXT NOT NULL DEFAULT '', version INTEGER NOT NULL DEFAULT 0, needs_review INTEGER NOT NULL DEFAULT 0,
    PRIMARY KEY (recording_id, track_id)
);
CREATE TABLE audit (
    id INTEGER PRIMARY KEY AUTOINCREMENT, decision TEXT NOT NULL, recording_id INTEGER NOT NULL, track_id INTEGER NOT NULL,
    at TEXT NOT NULL, annotator TEXT NOT NULL, field TEXT NOT NULL, old TEXT, new TEXT
);
INSERT INTO labels VALUES (7, 3, 'car', '', 'S_in', 'N_out', 'left', 120, 'straight', 110, 'corrected', 'ana', '2026-01-02T03:04:05+00:00', 'a note', 2, 0);
INSERT INTO labels VALUES (7, 4, 'car', '', 'S_in', 'E_out', 'right', 90, 'right', 90, 'auto', '', '', '', 0, 1);
INSERT INTO audit (decision, recording_id, track_id, at, annotator, field, old, new) VALUES ('d1', 7, 3, '2026-01-02T03:04:05+00:00', 'ana', 'maneuver', 'straight', 'left');
"""


def test_a_store_from_before_rounds_opens_and_migrates_with_nothing_lost(tmp_path: Path) -> None:
    path = tmp_path / "labels.sqlite"
    with sqlite3.connect(path) as connection:
        connection.executescript(OLD_SCHEMA)
        before_labels = connection.execute("SELECT * FROM labels ORDER BY track_id").fetchall()
        before_audit = connection.execute("SELECT * FROM audit").fetchall()
    store = LabelStore(path)
    with sqlite3.connect(path) as connection:
        assert connection.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 3
        # Version 2 adds what a recording is known by, empty until the recording is next opened;
        # version 3 keys every row by its dataset, unknown here until a dataset opens the store.
        after = connection.execute("SELECT * FROM labels ORDER BY track_id").fetchall()
        assert after == [(*row, "", "") for row in before_labels]
        assert connection.execute("SELECT * FROM audit").fetchall() == [(*row, "") for row in before_audit]
    assert store.get(7, 3).values["note"] == "a note"
    rounds = ReviewRounds(store)
    rounds.create(
        "after",
        pd.DataFrame({"recording_id": [7, 7], "track_id": [3, 4], "frame_rate_hz": [25.0, 25.0]}),
        annotators=["ana", "bo"],
        double_share=1.0,
        created_by="ana",
    )
    assert len(rounds.tracks("after")) == 2
    opened = LabelStore(path, "ind")  # the one dataset such a store held takes its rows, audit and rounds
    assert opened.get(7, 3).values["note"] == "a note" and opened.datasets() == ["ind"]
    assert list(opened.audit()["field"]) == ["maneuver"] and ReviewRounds(opened).names() == ["after"]
    LabelStore(path)  # a second open migrates nothing again
    with sqlite3.connect(path) as connection:
        connection.execute("PRAGMA user_version = 99")
    with pytest.raises(IntentError, match="version 99, made by a newer INTENT Studio"):
        LabelStore(path)


def test_kappa_on_a_round_where_the_two_always_disagree(store: LabelStore) -> None:
    rounds, tracks = _round(store, share=1.0)
    keys = [(int(r), int(t)) for r, t in zip(tracks["recording_id"], tracks["track_id"], strict=True)]
    for index, (r, t) in enumerate(keys):
        # Each says left and right equally often, never what the other says.
        rounds.decide("r", r, t, "ana", maneuver=["left", "right"][index % 2])
        rounds.decide("r", r, t, "bo", maneuver=["right", "left"][index % 2])
    report = rounds.agreement("r")
    (pair,) = report.pairs
    ana = ["left", "right"] * 10
    bo = ["right", "left"] * 10
    assert pair.kappa.kappa == pytest.approx(cohen_kappa_score(ana, bo)) == pytest.approx(-1.0)
    assert report.disagreements == 20 and pair.kappa.observed == 0.0
    assert set(pair.per_class) == {"left", "right"} and pair.per_class["left"].kappa == pytest.approx(-1.0)
    assert np.trace(pair.confusion.to_numpy()) == 0


def test_two_reviewers_deciding_one_track_at_the_same_moment_still_make_it_final(store: LabelStore) -> None:
    """Each decision reads the other's under the store's write lock: with reads before it, two
    reviewers at the same moment each saw one decision of two and neither wrote the final label."""
    import threading

    _, tracks = _round(store, share=1.0)
    keys = [(int(r), int(t)) for r, t in zip(tracks["recording_id"], tracks["track_id"], strict=True)]
    errors: list[BaseException] = []
    for r, t in keys:
        barrier = threading.Barrier(2)

        def decide(person: str, r: int = r, t: int = t, barrier: threading.Barrier = barrier) -> None:
            try:
                separate = ReviewRounds(LabelStore(store.path))  # a session of its own, as a second browser
                barrier.wait()
                separate.decide("r", r, t, person, maneuver="u_turn")
            except BaseException as error:  # reported below
                errors.append(error)

        threads = [threading.Thread(target=decide, args=(person,)) for person in ("ana", "bo")]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        assert not errors, errors
    final = store.labels().set_index(["recordingId", "trackId"])
    assert all(final.loc[key, "annotator"] == "ana & bo" and final.loc[key, "maneuver"] == "u_turn" for key in keys)
