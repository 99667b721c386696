"""Models page in a real browser: train a tiny model, watch it finish, find it listed and usable."""

from __future__ import annotations

import pytest

from tests.browser.conftest import assert_no_exception, by_key, screenshot, script_runs, wait_for_app

pytestmark = pytest.mark.browser


def _fill(page, key: str, value: str) -> None:
    field = by_key(page, key, "input")
    field.fill(value)
    field.press("Tab")


def test_train_a_tiny_model_in_the_browser(page, app_url: str) -> None:
    # A Playback tab opened before the training: it must list the new model without a reload.
    playback_tab = page.context.new_page()
    playback_tab.goto(app_url)
    wait_for_app(playback_tab)
    playback_tab.locator('[data-player="root"]').wait_for(timeout=60_000)
    page.goto(f"{app_url}/models")
    wait_for_app(page)
    page.get_by_role("heading", name="Models").wait_for(timeout=60_000)
    assert_no_exception(page)
    _fill(page, "train_name", "browser-tiny")
    _fill(page, "train_epochs", "2")
    _fill(page, "train_layers", "1")
    _fill(page, "train_units", "8")
    _fill(page, "train_ensemble", "1")  # one network, not the preset's three: the job is what is under test
    by_key(page, "train_submit", "button").click()
    # The job runs niced (a background job leaves the cores to the app); beside the suite's other
    # worker at normal priority it took 85-91 s in three clean-clone runs and over 180 s in one.
    page.get_by_text("train finished", exact=False).wait_for(timeout=420_000)
    # The finished job is a small table of the model against its baselines, never a raw dict.
    assert page.get_by_text("{'", exact=False).count() == 0
    page.locator('[data-testid="stDataFrame"]').first.wait_for(timeout=30_000)
    assert page.locator('[data-testid="stPlotlyChart"]').count() >= 1, "live training curves"
    screenshot(page, "models-trained")
    page.get_by_role("tab", name="Saved models").click()
    page.get_by_text("Every model listed here can be chosen on the Playback page.").wait_for(timeout=30_000)
    assert_no_exception(page)
    screenshot(page, "models-saved")

    page = playback_tab  # no reload: the page noticed the new model folder by itself
    page.bring_to_front()
    before = script_runs(page)
    by_key(page, "pb_model").click()
    page.get_by_role("option", name="browser-tiny").click(timeout=30_000)
    wait_for_app(page, since=before)
    page.wait_for_function("() => Number(document.querySelector('[data-player=\"root\"]')?.dataset.draws) > 0", timeout=60_000)
    assert_no_exception(page)
    screenshot(page, "playback-with-new-model")
