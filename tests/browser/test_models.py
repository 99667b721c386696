"""Models page in a real browser: train a tiny model, watch it finish, find it listed and usable."""

from __future__ import annotations

import pytest

from tests.browser.conftest import assert_no_exception, screenshot, wait_for_app

pytestmark = pytest.mark.browser


def _fill_number(page, label: str, value: str) -> None:
    field = page.get_by_role("spinbutton", name=label, exact=True)
    field.fill(value)
    field.press("Tab")


def test_train_a_tiny_model_in_the_browser(page, app_url: str) -> None:
    page.goto(f"{app_url}/models")
    wait_for_app(page)
    page.get_by_role("heading", name="Models").wait_for(timeout=60_000)
    assert_no_exception(page)
    page.get_by_role("textbox", name="Model name").fill("browser-tiny")
    _fill_number(page, "Epochs", "2")
    _fill_number(page, "LSTM layers", "1")
    _fill_number(page, "Units", "8")
    page.get_by_role("button", name="Start training").click()
    page.get_by_text("train finished", exact=False).wait_for(timeout=180_000)
    assert page.locator('[data-testid="stPlotlyChart"]').count() >= 1, "live training curves"
    screenshot(page, "models-trained")
    page.get_by_role("tab", name="Saved models").click()
    page.get_by_text("Every model listed here can be chosen on the Playback page.").wait_for(timeout=30_000)
    assert_no_exception(page)
    screenshot(page, "models-saved")

    page.goto(app_url)
    wait_for_app(page)
    page.locator('[data-testid="stPlotlyChart"]').first.wait_for(timeout=60_000)
    page.get_by_label("Intention model").click()
    page.get_by_role("option", name="browser-tiny").click()
    wait_for_app(page)
    page.locator('[data-testid="stPlotlyChart"]').first.wait_for(timeout=60_000)
    assert_no_exception(page)
    screenshot(page, "playback-with-new-model")
