"""Review in a real browser: accept one track, correct the next with a key, download the CSV."""

from __future__ import annotations

import re

import pandas as pd
import pytest
from playwright.sync_api import expect

from tests.browser.conftest import assert_no_exception, by_key, screenshot, wait_for_app

pytestmark = pytest.mark.browser
TRACK = re.compile(r"Track (\d+) · ")


def _current_track(page) -> int:
    heading = page.locator("h3", has_text="Track ").first.inner_text()
    return int(TRACK.search(heading).group(1))


def _wait_enabled(page, key: str) -> None:
    """Until the button with ``key`` is drawn enabled (the run that saw the annotator name)."""
    page.wait_for_function(
        f"() => [...document.querySelectorAll('.st-key-{key} button')].some(b => !b.disabled && b.offsetParent !== null)", timeout=30_000
    )


def test_accept_correct_with_a_key_undo_and_download(page, app_url: str, tmp_path) -> None:
    page.goto(f"{app_url}/review")
    wait_for_app(page)
    page.get_by_role("heading", name="Review").first.wait_for(timeout=60_000)
    by_key(page, "annotator", "input").fill("browser-annotator")
    by_key(page, "annotator", "input").press("Enter")
    wait_for_app(page)
    _wait_enabled(page, "rv_accept")
    page.wait_for_url(re.compile(r"[?&]annotator=browser-annotator"), timeout=30_000)
    wait_for_app(page)
    accepted = _current_track(page)
    buttons_at = by_key(page, "rv_accept").bounding_box()["y"]
    by_key(page, "rv_accept", "button").click()
    page.get_by_text(f"Track {accepted}: accepted").wait_for(timeout=30_000)
    assert page.locator('[data-testid="stToast"]').count() >= 1, "a toast, not a box that pushes the buttons down"
    # The message shows before the run has re-created the buttons: a key pressed now could reach
    # the previous run's button (a save refused as stale, which is right, but not this test's point).
    wait_for_app(page)
    corrected = _current_track(page)
    assert corrected != accepted
    assert abs(by_key(page, "rv_accept").bounding_box()["y"] - buttons_at) < 2, "the decision buttons stay in place"
    page.wait_for_function("() => typeof document.__intentKeys === 'function'", timeout=30_000)
    page.evaluate("() => document.activeElement && document.activeElement.blur()")  # keys go to the page, not an input
    page.keyboard.press("l")
    try:
        page.get_by_text(f"Track {corrected}: corrected as left").wait_for(timeout=30_000)
    finally:
        screenshot(page, "review-after-key")
    wait_for_app(page)
    assert_no_exception(page)
    screenshot(page, "review")

    # Undo shows the track undone, then redo the correction for the export below.
    by_key(page, "rv_undo", "button").click()
    page.get_by_text(f"Undid the last decision on track {corrected}.").wait_for(timeout=30_000)
    wait_for_app(page)
    page.wait_for_function(
        f"() => [...document.querySelectorAll('h3')].some(h => h.innerText.startsWith('Track {corrected} '))", timeout=30_000
    )
    assert _current_track(page) == corrected, "undo goes back to the undone track"
    by_key(page, "rv_left", "button").click()
    page.get_by_text(f"Track {corrected}: corrected as left").wait_for(timeout=30_000)
    wait_for_app(page)

    # The track loop is the browser player: space plays it, and it reports where it paused.
    wait_for_app(page)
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
