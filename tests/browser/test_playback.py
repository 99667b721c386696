"""Playback in a real browser: every page opens cleanly, playing advances, a clicked vehicle's
timeline appears."""

from __future__ import annotations

import re
import time

import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeoutError

from tests.browser.conftest import assert_no_exception, screenshot, wait_for_app

pytestmark = pytest.mark.browser
FRAME_PATTERN = re.compile(r"frame (\d+) / (\d+)")


def _current_frame(page) -> int:
    text = page.locator('[data-testid="stCaptionContainer"]', has_text="frame ").last.inner_text()
    match = FRAME_PATTERN.search(text)
    assert match, text
    return int(match.group(1))


def test_pages_open_without_exceptions(page, app_url: str) -> None:
    for path, title in (("", "Playback"), ("recordings", "Recordings")):
        page.goto(f"{app_url}/{path}")
        wait_for_app(page)
        page.get_by_role("heading", name=title).wait_for(timeout=60_000)
        page.wait_for_timeout(500)
        assert_no_exception(page)
        screenshot(page, title.lower())


def _click_until_shown(page, label: str, expected: str, tries: int = 3) -> None:
    """Click ``label`` until ``expected`` shows. While playing, a click that lands during one of
    the map's timed reruns can be lost on a busy machine (issue 13 is about exactly that); the
    test is about playback advancing, so it retries the click, on a condition, never a sleep."""
    for attempt in range(tries):
        page.get_by_role("button", name=label).click()
        try:
            page.get_by_role("button", name=expected).wait_for(timeout=10_000)
            return
        except PlaywrightTimeoutError:
            if attempt == tries - 1:
                raise


def test_play_advances_and_a_clicked_vehicle_shows_its_timeline(page, app_url: str) -> None:
    page.goto(app_url)
    wait_for_app(page)
    page.locator('[data-testid="stPlotlyChart"]').first.wait_for(timeout=60_000)
    start = _current_frame(page)
    page.wait_for_function("() => typeof document.__intentKeys === 'function'", timeout=30_000)
    page.keyboard.press("ArrowRight")
    page.wait_for_function(
        "() => [...document.querySelectorAll('[data-testid=\"stCaptionContainer\"]')].some(e => e.innerText.startsWith('frame 1 /'))"
    )
    start = _current_frame(page)
    assert start == 1, "the right arrow key steps one frame"
    page.get_by_role("button", name="Play").click()
    page.get_by_role("button", name="Pause").wait_for(timeout=20_000)
    time.sleep(4.0)
    _click_until_shown(page, "Pause", "Play")
    wait_for_app(page)
    advanced = _current_frame(page)
    assert advanced >= start + 25, f"played from frame {start} to {advanced} in 4 s"
    assert_no_exception(page)

    # Click the first vehicle on the map at its true position (Plotly's axis transforms).
    target = page.evaluate(
        """() => {
            const graph = document.querySelector('[data-testid="stPlotlyChart"] .js-plotly-plot');
            const agents = graph.data.find(t => t.name === 'agents');
            const box = graph.querySelector('.nsewdrag').getBoundingClientRect();
            const xa = graph._fullLayout.xaxis, ya = graph._fullLayout.yaxis;
            return {x: box.left + xa.l2p(agents.x[0]), y: box.top + ya.l2p(agents.y[0]), track: agents.customdata[0]};
        }"""
    )
    page.mouse.click(target["x"], target["y"])
    try:
        page.get_by_text(f"Track {target['track']}", exact=True).first.wait_for(timeout=30_000)
    finally:
        screenshot(page, "playback-after-click")
    wait_for_app(page)
    page.get_by_text("speed (m/s)").first.wait_for(timeout=30_000)
    assert page.locator('[data-testid="stPlotlyChart"]').count() >= 2, "the selected track's time series is shown"
    assert_no_exception(page)
    screenshot(page, "playback-selected-track")


def test_a_page_url_opened_first_goes_through_the_app_navigation(browser, tmp_path) -> None:
    """Right after a server start, /recordings must still get the app's navigation and layout."""
    from tests.browser.conftest import private_app

    with private_app(tmp_path) as url:
        page = browser.new_page(viewport={"width": 1500, "height": 1100})
        page.goto(f"{url}/recordings")
        wait_for_app(page)
        page.get_by_role("heading", name="Recordings").wait_for(timeout=60_000)
        navigation = page.locator('[data-testid="stSidebarNav"]').inner_text().split()
        assert navigation == ["Playback", "Roads", "Review", "Models", "Recordings"]
        assert_no_exception(page)
        page.close()
