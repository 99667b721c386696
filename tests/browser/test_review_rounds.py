"""A review round in real browsers: two annotators at once on one server and one store, a round of
20 tracks with 5 reviewed twice, two disagreements, an adjudicator, the export and the audit (#33)."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest
from sklearn.metrics import cohen_kappa_score

from intent_core.store import LabelStore
from tests.browser.conftest import assert_no_exception, by_key, private_app, screenshot, script_runs, wait_for_app
from ui.review_rounds import figure_text

pytestmark = pytest.mark.browser
TRACK = re.compile(r"Track (\d+) · ")
# The loop's foot and the lowest decision button lie inside the window.
LOOP_IN_VIEW = """() => {
    const stage = document.querySelector('[data-player="root"] .intent-player-stage');
    const buttons = Array.from(document.querySelectorAll('.st-key-rv_actions button')).filter((b) => b.offsetParent !== null);
    return stage && buttons.length === 10 && stage.getBoundingClientRect().bottom <= innerHeight
        && Math.max(...buttons.map((b) => b.getBoundingClientRect().bottom)) <= innerHeight;
}"""
OTHER_MANEUVER = {"left": ("r", "right"), "right": ("l", "left"), "straight": ("l", "left")}


def _open(browser, url: str, annotator: str):
    context = browser.new_context(viewport={"width": 1500, "height": 1300})
    page = context.new_page()
    page.goto(f"{url}/review?annotator={annotator}")
    wait_for_app(page)
    page.get_by_role("heading", name="Review").first.wait_for(timeout=60_000)
    return page


def _choose_round(page, name: str, role: str | None = None) -> None:
    page.get_by_role("tab", name="Rounds").click()
    before = script_runs(page)
    by_key(page, "rv_round").click()
    page.get_by_role("option", name=name).click()
    wait_for_app(page, since=before)
    if role is not None:
        before = script_runs(page)
        by_key(page, "rv_round_role").get_by_text(role).click()
        wait_for_app(page, since=before)
    page.get_by_role("tab", name="Review").click()


def _header(page) -> tuple[int, str]:
    """The current track's id and the line under its heading."""
    heading = page.locator("h3", has_text="Track ").first
    heading.wait_for(timeout=30_000)
    line = page.get_by_text(re.compile(r"^round .* automatic: ")).first.inner_text()
    return int(TRACK.search(heading.inner_text()).group(1)), line


def _press(page, key: str, expected: str) -> None:
    before = script_runs(page)
    page.evaluate("() => document.activeElement && document.activeElement.blur()")  # keys go to the page
    page.keyboard.press(key)
    try:
        page.get_by_text(expected).first.wait_for(timeout=30_000)
    except Exception:
        screenshot(page, "review-round-after-key")  # what the page showed instead
        raise
    wait_for_app(page, since=before)


def test_two_annotators_a_round_with_two_disagreements_and_their_adjudication(browser, tmp_path: Path) -> None:
    workspace = tmp_path / "workspace"
    workspace.mkdir()
    with private_app(workspace) as url:
        ana = _open(browser, url, "ana")
        ana.get_by_role("tab", name="Rounds").click()
        by_key(ana, "rv_round_name", "input").fill("pilot")
        by_key(ana, "rv_round_tracks", "input").fill("20")
        by_key(ana, "rv_round_annotators", "input").fill("ana, bo")
        by_key(ana, "rv_round_adjudicator", "input").fill("cy")
        thumb = by_key(ana, "rv_round_share").get_by_role("slider")
        thumb.focus()
        thumb.press("ArrowRight")  # 20% -> 25%: 5 of the 20 tracks reviewed twice
        before = script_runs(ana)
        by_key(ana, "rv_round_create", "button").click()
        ana.get_by_text("Round pilot: 20 tracks, 5 reviewed twice, for ana, bo").wait_for(timeout=60_000)
        wait_for_app(ana, since=before)
        assert_no_exception(ana)
        ana.get_by_role("tab", name="Review").click()

        bo = _open(browser, url, "bo")
        _choose_round(bo, "pilot")
        ana.get_by_text(re.compile(r"round pilot, recording 01: 0 / 1\d of your tracks decided")).wait_for(timeout=30_000)
        bo.get_by_text(re.compile(r"round pilot, recording 01: 0 / 1\d of your tracks decided")).wait_for(timeout=30_000)

        # Both at once, one key each in turn: ana accepts every track; bo accepts too, but calls
        # two of the double tracks another maneuver than the automatic one.
        decided = {"ana": 0, "bo": 0}
        disagreed: list[int] = []
        seen: dict[str, set[int]] = {"ana": set(), "bo": set()}
        while True:
            moved = False
            for name, page in (("ana", ana), ("bo", bo)):
                if page.get_by_text(re.compile(r"^Round pilot: nothing of yours to review")).count():
                    continue
                track, line = _header(page)
                if track in seen[name]:
                    continue  # the queue came round: every track of theirs is decided
                seen[name].add(track)
                assert "yours: not decided" in line, f"{name} sees a decision on track {track} before making one: {line}"
                other = "bo" if name == "ana" else "ana"
                assert f"{other}:" not in line and f"by {other}" not in line, f"{name} sees {other}'s decision: {line}"
                automatic = re.search(r"automatic: (\S+)", line).group(1)
                if name == "bo" and "double review" in line and len(disagreed) < 2 and automatic in OTHER_MANEUVER:
                    key, maneuver = OTHER_MANEUVER[automatic]
                    _press(page, key, f"Track {track}: corrected as {maneuver}")
                    disagreed.append(track)
                else:
                    _press(page, "a", f"Track {track}: accepted")
                decided[name] += 1
                moved = True
            if not moved:
                break
        assert decided["ana"] + decided["bo"] == 25 and len(disagreed) == 2, (decided, disagreed)
        bo.get_by_text(re.compile(r"round pilot, recording 01: (\d+) / \1 of your tracks decided")).wait_for(timeout=30_000)

        # The adjudicator sees both decisions side by side, and decides: u-turn on both.
        cy = _open(browser, url, "cy")
        _choose_round(cy, "pilot", "adjudicate disagreements")
        cy.get_by_text("round pilot, recording 01: 2 to adjudicate").wait_for(timeout=30_000)
        # On a laptop screen the header with both decisions still leaves the loop in view.
        cy.set_viewport_size({"width": 1366, "height": 768})
        try:
            cy.wait_for_function(LOOP_IN_VIEW, timeout=30_000)
        finally:
            screenshot(cy, "review-round-adjudicate-1366x768")
        cy.set_viewport_size({"width": 1500, "height": 1300})
        adjudicated = []
        for _ in range(2):
            track, line = _header(cy)
            assert "ana: accepted" in line and "bo: corrected" in line, line
            _press(cy, "t", f"Track {track}: corrected as u_turn (adjudicated)")
            adjudicated.append(track)
        assert sorted(adjudicated) == sorted(disagreed)
        cy.get_by_text(re.compile(r"^Round pilot: nothing to adjudicate")).wait_for(timeout=30_000)

        # The export holds the final labels: adjudicated, agreed, single.
        cy.get_by_role("tab", name="Export").click()
        with cy.expect_download() as download:
            by_key(cy, "rv_dl_one", "button").click()
        download.value.save_as(tmp_path / "labels.csv")
        labels = pd.read_csv(tmp_path / "labels.csv", keep_default_na=False).set_index("trackId")
        for track in disagreed:
            assert (labels.loc[track, "maneuver"], labels.loc[track, "annotator"]) == ("u_turn", "cy")
        assert (labels["annotator"] == "ana & bo").sum() == 3, "the three agreed double tracks"
        assert (labels["status"] != "auto").sum() == 20
        with cy.expect_download() as download:
            by_key(cy, "rv_dl_decisions", "button").click()
        download.value.save_as(tmp_path / "decisions.csv")
        decisions = pd.read_csv(tmp_path / "decisions.csv", keep_default_na=False)
        assert len(decisions) == 27 and set(decisions["round"]) == {"pilot"}
        assert decisions.groupby("role").size().to_dict() == {"adjudication": 2, "review": 25}

        # The audit holds every step: each decision, and each final label written.
        store = LabelStore(workspace / "labels.sqlite")
        audit = store.audit(1)
        assert (audit["field"] == "round:pilot").sum() == 27
        assert set(audit.loc[audit["field"] == "round:pilot", "annotator"]) == {"ana", "bo", "cy"}

        # The Rounds tab: the kappa it shows is scikit-learn's on the exported decisions.
        double = decisions[decisions["role"] == "review"].groupby("trackId").filter(lambda g: len(g) == 2)
        pairs = double.pivot(index="trackId", columns="annotator", values="maneuver")
        expected_kappa = cohen_kappa_score(pairs["ana"], pairs["bo"])
        cy.get_by_role("tab", name="Rounds").click()
        agreement = by_key(cy, "rv_round_agreement")
        try:
            agreement.wait_for(timeout=60_000)
        finally:
            screenshot(cy, "review-round-agreement")
        assert_no_exception(cy)
        kappa_text = agreement.inner_text()
        assert figure_text(round(expected_kappa, 3)) in kappa_text, (expected_kappa, kappa_text)
        for page in (ana, bo, cy):
            page.context.close()
