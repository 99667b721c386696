"""The Review page's maneuver keys decide what they say (#29): the automatic maneuver again is an
accept, unknown leaves no event frame."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd

from intent_core.store import LabelStore
from tests.fakes.app_pages import open_page
from ui.state import escape_markdown


def _current_track(app) -> int:
    header = next(m.value for m in app.markdown if m.value.startswith("### Track"))
    return int(re.match(r"### Track (\d+) ", header).group(1))


def test_the_automatic_maneuvers_key_accepts_and_unknown_clears_the_event_frame(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = open_page("pages/review.py")
    app.sidebar.text_input(key="annotator").set_value("ana").run()
    store = LabelStore(tmp_path / "ws" / "labels.sqlite")
    first = _current_track(app)
    auto = store.table(1).set_index("track_id").loc[first, "auto_maneuver"]
    assert auto in ("straight", "left", "right", "u_turn")
    app.button(key=f"rv_{auto}").click().run()
    assert not app.exception
    decided = store.table(1).set_index("track_id").loc[first]
    assert decided["status"] == "accepted" and decided["maneuver"] == auto and decided["annotator"] == "ana"

    second = _current_track(app)
    assert second != first, "a verdict moves on to the next track"
    for _ in range(30):  # on to a track that has an event frame to clear
        if pd.notna(store.table(1).set_index("track_id").loc[second, "event_frame"]):
            break
        app.button(key="rv_next").click().run()
        second = _current_track(app)
    assert pd.notna(store.table(1).set_index("track_id").loc[second, "event_frame"])
    app.button(key="rv_unknown").click().run()
    decided = store.table(1).set_index("track_id").loc[second]
    assert decided["status"] == "corrected" and decided["maneuver"] == "unknown" and pd.isna(decided["event_frame"])


def test_a_new_session_resumes_at_the_first_undecided_track(tmp_path: Path, monkeypatch) -> None:
    """A reload (a new session) starts at the first track still automatic, not at "1 of N"."""
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = open_page("pages/review.py")
    app.sidebar.text_input(key="annotator").set_value("ana").run()
    decided = [_current_track(app)]
    app.button(key="rv_accept").click().run()
    decided.append(_current_track(app))
    app.button(key="rv_reject").click().run()
    waiting = _current_track(app)
    assert waiting not in decided

    again = open_page("pages/review.py")
    again.sidebar.text_input(key="annotator").set_value("ana").run()
    assert _current_track(again) == waiting
    header = next(m.value for m in again.markdown if m.value.startswith("### Track"))
    assert " · 3 of " in header, header


def test_the_queue_opens_with_the_shipped_models_guess_and_a_decision_does_not_recompute_it(tmp_path: Path, monkeypatch) -> None:
    """#29: with a model at hand, Review no longer opens on "no model". The guess is the model's on
    the automatic labels, so a keypress never waits for the model; Mispredictions, which scores
    the current labels, waits for a model to be chosen."""
    import intent_core.model.inference as inference
    from intent_core.data import load_recording
    from intent_core.labelling import label_recording
    from intent_core.model.checkpoint import IntentModel
    from intent_core.roadmap import Roadmap, roadmap_filename
    from intent_core.workspace import SAMPLE_DATA_DIR, SHIPPED_MODELS_DIR

    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = open_page("pages/review.py")
    app.sidebar.text_input(key="annotator").set_value("ana").run()
    shipped = str(SHIPPED_MODELS_DIR / "intent-base")
    assert app.selectbox(key="rv_model").value == shipped and app.selectbox(key="rv_mis_model").value is None
    track = _current_track(app)
    recording = load_recording(SAMPLE_DATA_DIR, 1, use_cache=False)
    roadmap = Roadmap.load(SAMPLE_DATA_DIR / roadmap_filename(recording.location_id))
    automatic = label_recording(recording, roadmap).labels
    guess = inference.review_predictions(IntentModel.load(Path(shipped)), recording, automatic, roadmap).per_track.set_index("trackId")
    assert track in guess.index, "the first track in the queue is one the model predicts"
    expected = f"Model: **{guess.loc[track, 'predicted']}** ({guess.loc[track, 'confidence']:.0%})"
    assert any(expected in caption.value for caption in app.caption), expected

    calls = []
    real = inference.review_predictions
    monkeypatch.setattr(inference, "review_predictions", lambda *a, **k: calls.append(1) or real(*a, **k))
    app.button(key="rv_left").click().run()
    assert not app.exception and calls == [], "a decision reran the model"
    app.selectbox(key="rv_mis_model").set_value(shipped).run()
    assert not app.exception and calls == [1], "Mispredictions scores the current labels (the decision made above included)"


def test_a_damaged_empty_or_busy_store_is_one_sentence_on_the_page(tmp_path: Path, monkeypatch) -> None:
    """#32: random bytes, a 0-byte file or a held write lock gave a raw traceback on Review."""
    import sqlite3

    import intent_core.store as store_module

    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    path = tmp_path / "ws" / "labels.sqlite"
    path.parent.mkdir(parents=True)
    for content, expected in ((b"\x8f\x00 random bytes " * 64, "is damaged"), (b"", "is an empty file (0 bytes), not a new store")):
        path.write_bytes(content)
        app = open_page("pages/review.py")
        assert not app.exception, app.exception
        assert [error.value for error in app.error] and escape_markdown(expected) in app.error[0].value, [e.value for e in app.error]
        assert path.read_bytes() == content, "the file is left as it was"
    path.unlink()
    LabelStore(path)  # a good, new store; then another process holds its write lock
    monkeypatch.setattr(store_module, "WAIT_S", 0.2)
    holder = sqlite3.connect(path, isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")
    try:
        app = open_page("pages/review.py")
        assert not app.exception and escape_markdown("is busy: its write lock is held by another process") in app.error[0].value
        assert app.button(key="rv_store_retry")
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    app.button(key="rv_store_retry").click().run()
    assert not app.exception and not app.error, "once the lock is gone the page opens"


def test_in_a_round_the_queue_is_the_annotators_and_a_double_track_is_blind(tmp_path: Path, monkeypatch) -> None:
    """#33: the Review tab in a round holds the annotator's own tracks; on a double track the other
    reviewer's decision and the labels row stay hidden until both decided; a reload resumes at the
    first track still waiting."""
    from intent_core.rounds import ReviewRounds, round_candidates

    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = open_page("pages/review.py")
    app.sidebar.text_input(key="annotator").set_value("bo").run()  # opens the store with recording 01
    store = LabelStore(tmp_path / "ws" / "labels.sqlite")
    rounds = ReviewRounds(store)
    rounds.create("r", round_candidates(store, {1: 25.0}), annotators=["ana", "bo"], double_share=0.5, created_by="t", max_tracks=8)
    tracks = rounds.tracks("r")
    double = tracks[tracks["double"]]
    first_double = int(double["track_id"].iloc[0])
    rounds.decide("r", 1, first_double, "ana", maneuver="u_turn", note="ana's secret")
    app.run()  # the round picker lists the new round
    app.selectbox(key="rv_round").set_value("r").run()
    assert not app.exception
    mine = [int(t) for t, who in zip(tracks["track_id"], tracks["reviewers"], strict=True) if "bo" in who]
    assert f"round r, recording 01: 0 / {len(mine)} of your tracks decided" in str(app.get("progress")[0].proto)
    seen = []
    for _ in range(len(mine)):
        track = _current_track(app)
        seen.append(track)
        page_text = " ".join(m.value for m in app.markdown)
        assert "ana's secret" not in page_text and "u_turn" not in page_text.split("automatic:")[-1].split("yours:")[0]
        if track == first_double:
            assert "double review (blind)" in page_text and "yours: not decided" in page_text
            assert "ana" not in page_text.split(f"### Track {track}")[1]
        app.button(key="rv_next").click().run()
    assert sorted(seen) == sorted(mine), "the queue is bo's round tracks, all of them"
    assert any("the table is read-only" in c.value for c in app.caption), "the Table tab would bypass the round"
    app.button(key="rv_accept").click().run()  # bo decides the track shown
    decided = seen[0]
    again = open_page("pages/review.py")
    again.sidebar.text_input(key="annotator").set_value("bo").run()
    again.selectbox(key="rv_round").set_value("r").run()
    assert not again.exception
    assert _current_track(again) != decided and _current_track(again) in mine, "a new session resumes at a track still waiting"
    assert rounds.own_decision("r", 1, decided, "bo").status == "accepted"
