"""Review in a real browser: accept one track, correct the next with a key, download the CSV."""

from __future__ import annotations

import re

import pandas as pd
import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeoutError
from playwright.sync_api import expect

from tests.browser.conftest import assert_no_exception, by_key, screenshot, script_runs, wait_for_app

pytestmark = pytest.mark.browser
TRACK = re.compile(r"Track (\d+) · ")


def _current_track(page) -> int:
    heading = page.locator("h3", has_text="Track ").first.inner_text()
    return int(TRACK.search(heading).group(1))


def _automatic_maneuver(page) -> str:
    """The current track's automatic maneuver, from the line under its heading ("automatic: **left**")."""
    line = page.get_by_text(re.compile(r"automatic: ")).first.inner_text()
    return re.search(r"automatic: (\S+)", line).group(1)


def _wait_enabled(page, key: str) -> None:
    """Until the button with ``key`` is drawn enabled (the run that saw the annotator name)."""
    page.wait_for_function(
        f"() => [...document.querySelectorAll('.st-key-{key} button')].some(b => !b.disabled && b.offsetParent !== null)", timeout=30_000
    )


def test_accept_correct_with_a_key_undo_and_download(page, app_url: str, tmp_path) -> None:
    page.goto(f"{app_url}/review")
    wait_for_app(page)
    page.get_by_role("heading", name="Review").first.wait_for(timeout=60_000)
    before = script_runs(page)
    by_key(page, "annotator", "input").fill("browser-annotator")
    by_key(page, "annotator", "input").press("Enter")
    wait_for_app(page, since=before)
    _wait_enabled(page, "rv_accept")
    page.wait_for_url(re.compile(r"[?&]annotator=browser-annotator"), timeout=30_000)
    wait_for_app(page)
    accepted = _current_track(page)
    buttons_at = by_key(page, "rv_accept").bounding_box()["y"]
    before = script_runs(page)
    by_key(page, "rv_accept", "button").click()
    page.get_by_text(f"Track {accepted}: accepted").wait_for(timeout=30_000)
    assert page.locator('[data-testid="stToast"]').count() >= 1, "a toast, not a box that pushes the buttons down"
    # The message shows before the run has re-created the buttons: a key pressed now could reach
    # the previous run's button (a save refused as stale, which is right, but not this test's point).
    wait_for_app(page, since=before)
    corrected = _current_track(page)
    assert corrected != accepted
    assert abs(by_key(page, "rv_accept").bounding_box()["y"] - buttons_at) < 2, "the decision buttons stay in place"
    page.wait_for_function("() => typeof document.__intentKeys === 'function'", timeout=30_000)
    page.evaluate("() => document.activeElement && document.activeElement.blur()")  # keys go to the page, not an input
    before = script_runs(page)
    page.keyboard.press("l")
    try:
        page.get_by_text(f"Track {corrected}: corrected as left").wait_for(timeout=30_000)
    finally:
        screenshot(page, "review-after-key")
    wait_for_app(page, since=before)
    assert_no_exception(page)
    screenshot(page, "review")

    # Undo shows the track undone, then redo the correction for the export below.
    before = script_runs(page)
    by_key(page, "rv_undo", "button").click()
    page.get_by_text(f"Undid the last decision on track {corrected}.").wait_for(timeout=30_000)
    wait_for_app(page, since=before)
    page.wait_for_function(
        f"() => [...document.querySelectorAll('h3')].some(h => h.innerText.startsWith('Track {corrected} '))", timeout=30_000
    )
    assert _current_track(page) == corrected, "undo goes back to the undone track"
    before = script_runs(page)
    by_key(page, "rv_left", "button").click()
    page.get_by_text(f"Track {corrected}: corrected as left").wait_for(timeout=30_000)
    wait_for_app(page, since=before)

    # The track loop is the browser player: space plays it, and it reports where it paused.
    page.wait_for_function("() => Number(document.querySelector('[data-player=\"root\"]')?.dataset.draws) > 0", timeout=30_000)
    page.evaluate("() => document.activeElement && document.activeElement.blur()")
    page.keyboard.press("Space")
    page.wait_for_function("() => document.querySelector('[data-player=\"root\"]').dataset.playing === 'true'", timeout=10_000)
    page.keyboard.press("Space")
    page.wait_for_function("() => document.querySelector('[data-player=\"root\"]').dataset.playing === 'false'", timeout=10_000)
    paused_at = page.locator('[data-player="root"]').get_attribute("data-frame")
    by_key(page, "rv_set_event", "button").filter(has_text=f"Set event frame to {paused_at}").wait_for(timeout=30_000)

    page.get_by_role("tab", name="Export").click()
    with page.expect_download() as download:
        page.get_by_role("button", name=re.compile("Labels CSV of recording")).click()
    path = tmp_path / "labels.csv"
    download.value.save_as(path)
    labels = pd.read_csv(path, keep_default_na=False).set_index("trackId")
    assert labels.loc[accepted, "status"] == "accepted" and labels.loc[accepted, "annotator"] == "browser-annotator"
    assert labels.loc[corrected, "status"] == "corrected" and labels.loc[corrected, "maneuver"] == "left"
    assert (labels.drop(index=[accepted, corrected])["status"] == "auto").all()

    # A new tab on the same address keeps the name: the decision buttons are enabled at once.
    fresh = page.context.new_page()
    assert "annotator=browser-annotator" in page.url, page.url
    fresh.goto(page.url)
    wait_for_app(fresh)
    expect(by_key(fresh, "annotator", "input")).to_have_value("browser-annotator", timeout=30_000)
    _wait_enabled(fresh, "rv_accept")
    fresh.close()


def _press_and_wait(page, key: str, text: str) -> None:
    before = script_runs(page)
    page.evaluate("() => document.activeElement && document.activeElement.blur()")  # keys go to the page, not an input
    page.keyboard.press(key)
    page.get_by_text(text).first.wait_for(timeout=30_000)
    wait_for_app(page, since=before)


def test_every_decision_key_moves_and_undoes_and_the_event_frame_is_the_paused_one(page, app_url: str, tmp_path) -> None:
    page.goto(f"{app_url}/review?annotator=key-annotator")
    wait_for_app(page)
    _wait_enabled(page, "rv_accept")
    page.wait_for_function("() => typeof document.__intentKeys === 'function'", timeout=30_000)
    # Only tracks nobody decided yet (the server's store is shared with the other tests): the
    # filters are folded away, open them first.
    page.get_by_text("Filters: status, maneuver, class, flagged, model").first.click()
    by_key(page, "rv_status").wait_for(timeout=30_000)
    for status in ("accepted", "corrected", "rejected"):
        before = script_runs(page)
        by_key(page, "rv_status").get_by_role("button", name=status).click()
        wait_for_app(page, since=before)
    decided = {}
    for key, outcome in (("a", "accepted"), ("s", "corrected as straight"), ("r", "corrected as right"),
                         ("t", "corrected as u_turn"), ("k", "corrected as unknown"), ("x", "rejected")):  # fmt: skip
        track = _current_track(page)
        if outcome.startswith("corrected as ") and _automatic_maneuver(page) == outcome.removeprefix("corrected as "):
            outcome = outcome.replace("corrected", "accepted")  # the automatic maneuver's own key is an accept (#29)
        _press_and_wait(page, key, f"Track {track}: {outcome}")
        decided[track] = outcome
        assert _current_track(page) != track, f"{key} moves on to the next track"
    here = _current_track(page)
    before = script_runs(page)
    page.keyboard.press("n")
    wait_for_app(page, since=before)
    assert _current_track(page) != here
    before = script_runs(page)
    page.keyboard.press("p")
    wait_for_app(page, since=before)
    assert _current_track(page) == here
    rejected = next(track for track, outcome in decided.items() if outcome == "rejected")
    _press_and_wait(page, "u", f"Undid the last decision on track {rejected}.")
    assert _current_track(page) == rejected, "undo goes back to the undone track"

    # Play the loop, pause it, and set the event frame where it paused.
    page.wait_for_function("() => Number(document.querySelector('[data-player=\"root\"]')?.dataset.draws) > 0", timeout=30_000)
    page.keyboard.press("Space")
    page.wait_for_function("() => document.querySelector('[data-player=\"root\"]').dataset.playing === 'true'", timeout=10_000)
    page.keyboard.press("Space")
    page.wait_for_function("() => document.querySelector('[data-player=\"root\"]').dataset.playing === 'false'", timeout=10_000)
    paused_at = int(page.locator('[data-player="root"]').get_attribute("data-frame"))
    button = by_key(page, "rv_set_event", "button").filter(has_text=f"Set event frame to {paused_at}")
    button.wait_for(timeout=30_000)
    before = script_runs(page)
    button.click()
    page.get_by_text(f"Track {rejected}: saved").first.wait_for(timeout=30_000)
    wait_for_app(page, since=before)

    # The per-frame CSV of the Export tab carries the decisions, frame by frame.
    page.get_by_role("tab", name="Export").click()
    before = script_runs(page)
    by_key(page, "rv_frames", "button").click()
    wait_for_app(page, since=before)
    with page.expect_download() as download:
        by_key(page, "rv_dl_frames", "button").click()
    frames = pd.read_csv(download.value.path(), keep_default_na=False)
    straight = next(track for track, outcome in decided.items() if outcome.endswith(" as straight"))
    assert (frames.loc[frames["trackId"] == straight, "maneuver"] == "straight").all()
    with page.expect_download() as download:
        page.get_by_role("button", name=re.compile("Labels CSV of recording")).click()
    labels = pd.read_csv(download.value.path(), keep_default_na=False).set_index("trackId")
    assert int(labels.loc[rejected, "eventFrame"]) == paused_at and labels.loc[rejected, "status"] != "rejected"
    assert_no_exception(page)


def test_a_misprediction_opens_in_playback_at_its_frame_with_its_track(page, app_url: str) -> None:
    page.goto(f"{app_url}/review")
    wait_for_app(page)
    page.get_by_role("tab", name="Mispredictions").click()
    before = script_runs(page)
    # A click that lands while the tab is still being drawn opens no list: open it until it shows.
    option = page.get_by_role("option", name="intent-base")
    for _ in range(3):
        by_key(page, "rv_mis_model").click()
        try:
            option.wait_for(timeout=10_000)
            break
        except PlaywrightTimeoutError:
            page.keyboard.press("Escape")
    option.click(timeout=10_000)
    wait_for_app(page, since=before)
    grid = by_key(page, "rv_mis_table").locator('[data-testid="stDataFrameResizable"]').first
    grid.wait_for(timeout=60_000)
    box = grid.bounding_box()
    before = script_runs(page)
    page.mouse.click(box["x"] + 14, box["y"] + 35 + 17)  # the first row's selection cell, under the header
    wait_for_app(page, since=before)
    opener = by_key(page, "rv_open", "button")
    label = opener.inner_text()
    match = re.search(r"Open track (\d+) at frame (\d+) in Playback", label)
    assert match, label
    track, frame = match.groups()
    opener.click()
    page.get_by_role("heading", name="Playback").wait_for(timeout=60_000)
    page.wait_for_function(
        "([frame, track]) => { const r = document.querySelector('[data-player=\"root\"]');"
        " return r && r.dataset.frame === frame && r.dataset.selected === track; }",
        arg=[frame, track],
        timeout=60_000,
    )
    assert_no_exception(page)


@pytest.mark.parametrize("width,height", [(1366, 768)])
def test_review_fits_a_laptop_screen(browser, app_url: str, width: int, height: int) -> None:
    """#29: at 1366x768 the decision buttons and the whole loop are in view, and no button label is cut."""
    page = browser.new_page(viewport={"width": width, "height": height})
    page.goto(f"{app_url}/review?annotator=layout-annotator")
    wait_for_app(page)
    page.wait_for_function("() => Number(document.querySelector('[data-player=\"root\"]')?.dataset.draws) > 0", timeout=60_000)
    # All ten decision buttons drawn (a run still under way on a busy machine may have drawn some).
    page.wait_for_function(
        "() => Array.from(document.querySelectorAll('.st-key-rv_actions button')).filter((b) => b.offsetParent !== null).length === 10",
        timeout=60_000,
    )
    boxes = page.evaluate(
        """() => {
            const rect = (element) => element.getBoundingClientRect();
            const stage = rect(document.querySelector('[data-player="root"] .intent-player-stage'));
            const buttons = Array.from(document.querySelectorAll('.st-key-rv_actions button')).filter((b) => b.offsetParent !== null);
            return {
                stageBottom: stage.bottom, height: innerHeight, count: buttons.length,
                lowestButton: Math.max(...buttons.map((b) => rect(b).bottom)),
                cut: buttons.filter((b) => [b, ...b.querySelectorAll('*')].some((e) =>
                    e.scrollWidth > e.clientWidth + 1 && (e === b || getComputedStyle(e).textOverflow === 'ellipsis'))).map((b) => b.innerText),
            };
        }"""
    )
    assert boxes["count"] == 10
    assert boxes["stageBottom"] <= boxes["height"] and boxes["lowestButton"] <= boxes["height"], boxes
    assert boxes["cut"] == [], f"labels cut: {boxes['cut']}"
    screenshot(page, f"review-{width}x{height}")
    assert_no_exception(page)
    page.close()
