"""The Rounds tab's pure parts: a decision and the notes in words, the table's figures, the heat map."""

from __future__ import annotations

import numpy as np

from intent_core.agreement import confusion_table
from intent_core.rounds import RoundDecision
from ui.review_rounds import decision_text, figure_text, notes_text, raters_confusion_figure


def _decision(status: str, maneuver: str, event_frame: int | None, note: str = "") -> RoundDecision:
    return RoundDecision(1, 2, "ana", "review", status, maneuver, event_frame, note, "2026-12-21T00:00:00+00:00", 1)


def test_a_decision_in_words_and_the_notes_beside_the_loop() -> None:
    assert decision_text(None) == "not decided"
    assert decision_text(_decision("corrected", "left", 120, "a note")) == "corrected **left** (event 120)", "the note is not in the header"
    assert decision_text(_decision("rejected", "left", None)) == "excluded (rejected) (no event frame)"
    text = notes_text({"ana": _decision("accepted", "left", 1, "*bold* [x](http://e)"), "bo": _decision("accepted", "left", 1), "cy": None})
    assert text == "ana's note: “\\*bold\\* \\[x\\]\\(http://e\\)”", "markup in a note is text"
    assert notes_text({"bo": None}) == "No notes from the reviewers."


def test_figures_read_as_people_read_them() -> None:
    assert [figure_text(v) for v in (0.4444, 60.0, 1.0, -0.152, float("nan"), None, 5, "ana")] == [
        "0.444",
        "60",
        "1",
        "-0.152",
        "–",
        "–",
        5,
        "ana",
    ]


def test_the_heat_map_shows_only_the_classes_either_used() -> None:
    table = confusion_table(
        np.array(["left", "right", "left"]), np.array(["left", "left", "left"]), ["straight", "left", "right"], ("ana", "bo")
    )
    figure = raters_confusion_figure(table)
    assert figure["data"][0]["x"] == ["left", "right"] and figure["data"][0]["z"] == [[2, 0], [1, 0]]
    assert figure["layout"]["yaxis"]["title"]["text"] == "ana" and figure["layout"]["xaxis"]["title"]["text"] == "bo"
