"""Road editor in a real browser: lasso a region, take a suggested heading range, save, reload."""

from __future__ import annotations

import re

import pytest

from tests.browser.conftest import assert_no_exception, by_key, private_app, screenshot, wait_for_app

pytestmark = pytest.mark.browser


def test_draw_a_region_with_the_lasso_save_and_reload(browser, tmp_path) -> None:
    with private_app(tmp_path) as url:
        page = browser.new_page(viewport={"width": 1500, "height": 1900})
        page.goto(f"{url}/roads")
        wait_for_app(page)
        page.get_by_role("heading", name="Roads").wait_for(timeout=60_000)
        page.get_by_text("8 regions").first.wait_for(timeout=60_000)
        graph = page.locator('[data-testid="stPlotlyChart"] .js-plotly-plot').first
        graph.wait_for(timeout=60_000)
        page.wait_for_timeout(1000)
        box = page.evaluate("""() => {
            const g = document.querySelector('[data-testid="stPlotlyChart"] .js-plotly-plot');
            const r = g.querySelector('.nsewdrag').getBoundingClientRect();
            return {x: r.left, y: r.top, w: r.width, h: r.height};
        }""")
        # A loop around the middle of the map (the junction), drawn as a mouse would.
        cx, cy, rx, ry = box["x"] + box["w"] * 0.5, box["y"] + box["h"] * 0.5, box["w"] * 0.08, box["h"] * 0.08
        import math

        points = [(cx + rx * math.cos(2 * math.pi * k / 24), cy + ry * math.sin(2 * math.pi * k / 24)) for k in range(25)]
        page.mouse.move(*points[0])
        page.mouse.down()
        for point in points[1:]:
            page.mouse.move(*point, steps=3)
        page.mouse.up()
        page.get_by_text("New region").first.wait_for(timeout=30_000)
        suggestion = by_key(page, "rd_suggest_0", "button")
        label = suggestion.inner_text()
        match = re.search(r"Use ([\d.]+)°–([\d.]+)° · covers \d+\.\d% of [\d,]+ rows", label)
        assert match, label
        low, high = float(match.group(1)), float(match.group(2))
        width = 360.0 if high - low >= 360.0 or (low, high) == (0.0, 360.0) else (high - low) % 360.0
        assert width >= 40.0, f"a suggested range is at least 40 degrees wide: {label}"
        suggestion.click()
        # The boxes take the suggestion on the run the click starts: wait for their values.
        page.wait_for_function(
            """([low, high]) => {
                const value = (key) => Number([...document.querySelectorAll(`.st-key-${key} input`)].find(i => i.offsetParent !== null)?.value);
                return value('rd_lo') === low && value('rd_hi') === high;
            }""",
            arg=[low, high],
            timeout=30_000,
        )
        wait_for_app(page)
        by_key(page, "rd_name", "input").fill("X_centre")
        by_key(page, "rd_name", "input").press("Tab")
        wait_for_app(page)
        by_key(page, "rd_add", "button").click()
        page.get_by_text("9 regions").first.wait_for(timeout=30_000)
        by_key(page, "rd_save", "button").click()
        page.get_by_text("Saved to").first.wait_for(timeout=30_000)
        assert_no_exception(page)

        page.reload()
        wait_for_app(page)
        page.get_by_text("9 regions").first.wait_for(timeout=60_000)
        assert (tmp_path / "roadmaps" / "location_101.roadmap.json").is_file()
        saved = (tmp_path / "roadmaps" / "location_101.roadmap.json").read_text()
        assert '"X_centre"' in saved
        page.locator('[data-testid="stPlotlyChart"]').first.wait_for(timeout=60_000)
        page.wait_for_timeout(1500)
        assert_no_exception(page)
        screenshot(page, "roads-reloaded")
        page.close()
