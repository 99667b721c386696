"""Review in a real browser: accept one track, correct the next with a key, download the CSV."""

from __future__ import annotations

import re

import pandas as pd
import pytest

from tests.browser.conftest import assert_no_exception, screenshot, wait_for_app

pytestmark = pytest.mark.browser
TRACK = re.compile(r"Track (\d+) · ")


def _current_track(page) -> int:
    heading = page.locator("h3", has_text="Track ").first.inner_text()
    return int(TRACK.search(heading).group(1))


def test_accept_correct_with_a_key_and_download(page, app_url: str, tmp_path) -> None:
    page.goto(f"{app_url}/review")
    wait_for_app(page)
    page.get_by_role("heading", name="Review").first.wait_for(timeout=60_000)
    page.get_by_role("textbox", name="Annotator").fill("browser-annotator")
    page.get_by_role("textbox", name="Annotator").press("Enter")
    wait_for_app(page)
    page.get_by_role("button", name="Accept", exact=True).wait_for(timeout=30_000)
    # Enabled once the run that saw the annotator name has drawn it (Streamlit keeps hidden copies too).
    page.wait_for_function(
        "() => [...document.querySelectorAll('button[data-testid^=stBaseButton]')]"
        ".some(b => b.innerText.trim() === 'Accept' && !b.disabled && b.offsetParent !== null)",
        timeout=30_000,
    )
    wait_for_app(page)
    accepted = _current_track(page)
    page.get_by_role("button", name="Accept", exact=True).click()
    page.get_by_text(f"Track {accepted}: accepted").wait_for(timeout=30_000)
    # The message shows before the run has re-created the buttons: a key pressed now could reach
    # the previous run's button (a save refused as stale, which is right, but not this test's point).
    wait_for_app(page)
    corrected = _current_track(page)
    assert corrected != accepted
    page.wait_for_function("() => typeof document.__intentKeys === 'function'", timeout=30_000)
    page.evaluate("() => document.activeElement && document.activeElement.blur()")  # keys go to the page, not an input
    page.keyboard.press("l")
    try:
        page.get_by_text(f"Track {corrected}: corrected as left").wait_for(timeout=30_000)
    finally:
        screenshot(page, "review-after-key")
    assert_no_exception(page)
    screenshot(page, "review")

    page.get_by_role("tab", name="Export").click()
    with page.expect_download() as download:
        page.get_by_role("button", name=re.compile("Labels CSV of recording")).click()
    path = tmp_path / "labels.csv"
    download.value.save_as(path)
    labels = pd.read_csv(path, keep_default_na=False).set_index("trackId")
    assert labels.loc[accepted, "status"] == "accepted" and labels.loc[accepted, "annotator"] == "browser-annotator"
    assert labels.loc[corrected, "status"] == "corrected" and labels.loc[corrected, "maneuver"] == "left"
    assert (labels.drop(index=[accepted, corrected])["status"] == "auto").all()
