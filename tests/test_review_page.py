"""The Review page's maneuver keys decide what they say (#29): the automatic maneuver again is an
accept, unknown leaves no event frame."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd

from intent_core.store import LabelStore
from tests.test_app_promises import _page


def _current_track(app) -> int:
    header = next(m.value for m in app.markdown if m.value.startswith("### Track"))
    return int(re.match(r"### Track (\d+) ", header).group(1))


def test_the_automatic_maneuvers_key_accepts_and_unknown_clears_the_event_frame(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = _page("pages/review.py")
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
    app = _page("pages/review.py")
    app.sidebar.text_input(key="annotator").set_value("ana").run()
    decided = [_current_track(app)]
    app.button(key="rv_accept").click().run()
    decided.append(_current_track(app))
    app.button(key="rv_reject").click().run()
    waiting = _current_track(app)
    assert waiting not in decided

    again = _page("pages/review.py")
    again.sidebar.text_input(key="annotator").set_value("ana").run()
    assert _current_track(again) == waiting
    header = next(m.value for m in again.markdown if m.value.startswith("### Track"))
    assert " · 3 of " in header, header
