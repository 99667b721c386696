"""Road editor in a real browser: lasso a region, take a suggested heading range, save, reload."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.browser.conftest import assert_no_exception, by_key, private_app, screenshot, script_runs, wait_for_app

pytestmark = pytest.mark.browser
# Plotly has laid the map out (its drag layer has a size) in lasso mode: a drag now draws a loop.
MAP_READY_FOR_LASSO = """() => {
    const g = document.querySelector('[data-testid="stPlotlyChart"] .js-plotly-plot');
    const drag = g && g.querySelector('.nsewdrag');
    return !!drag && drag.getBoundingClientRect().width > 100 && g._fullLayout && g._fullLayout.dragmode === 'lasso';
}"""


def test_draw_a_region_with_the_lasso_save_and_reload(browser, tmp_path) -> None:
    with private_app(tmp_path) as url:
        page = browser.new_page(viewport={"width": 1500, "height": 1900})
        page.goto(f"{url}/roads")
        wait_for_app(page)
        page.get_by_role("heading", name="Roads").wait_for(timeout=60_000)
        page.get_by_text("8 regions").first.wait_for(timeout=60_000)
        graph = page.locator('[data-testid="stPlotlyChart"] .js-plotly-plot').first
        graph.wait_for(timeout=60_000)
        page.wait_for_function(MAP_READY_FOR_LASSO, timeout=60_000)
        box = page.evaluate("""() => {
            const g = document.querySelector('[data-testid="stPlotlyChart"] .js-plotly-plot');
            const r = g.querySelector('.nsewdrag').getBoundingClientRect();
            return {x: r.left, y: r.top, w: r.width, h: r.height};
        }""")
        # A loop around the middle of the map (the junction), drawn as a mouse would.
        cx, cy, rx, ry = box["x"] + box["w"] * 0.5, box["y"] + box["h"] * 0.5, box["w"] * 0.08, box["h"] * 0.08
        import math

        points = [(cx + rx * math.cos(2 * math.pi * k / 24), cy + ry * math.sin(2 * math.pi * k / 24)) for k in range(25)]
        before = script_runs(page)
        page.mouse.move(*points[0])
        page.mouse.down()
        for point in points[1:]:
            page.mouse.move(*point, steps=3)
        page.mouse.up()
        page.get_by_text("New region").first.wait_for(timeout=30_000)
        wait_for_app(page, since=before)
        suggestion = by_key(page, "rd_suggest_0", "button")
        label = suggestion.inner_text()
        match = re.search(r"Use ([\d.]+)°–([\d.]+)° · covers \d+\.\d% of [\d,]+ rows", label)
        assert match, label
        low, high = float(match.group(1)), float(match.group(2))
        width = 360.0 if high - low >= 360.0 or (low, high) == (0.0, 360.0) else (high - low) % 360.0
        assert width >= 40.0, f"a suggested range is at least 40 degrees wide: {label}"
        before = script_runs(page)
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
        wait_for_app(page, since=before)
        before = script_runs(page)
        by_key(page, "rd_name", "input").fill("X_centre")
        by_key(page, "rd_name", "input").press("Tab")
        wait_for_app(page, since=before)
        before = script_runs(page)
        by_key(page, "rd_add", "button").click()
        page.get_by_text("9 regions").first.wait_for(timeout=30_000)
        wait_for_app(page, since=before)
        by_key(page, "rd_save", "button").click()
        page.get_by_text("Saved to").first.wait_for(timeout=30_000)
        assert_no_exception(page)

        page.reload()
        wait_for_app(page)
        page.get_by_text("9 regions").first.wait_for(timeout=60_000)
        assert (tmp_path / "roadmaps" / "ind" / "location_101.roadmap.json").is_file()
        saved = (tmp_path / "roadmaps" / "ind" / "location_101.roadmap.json").read_text()
        assert '"X_centre"' in saved
        page.locator('[data-testid="stPlotlyChart"]').first.wait_for(timeout=60_000)
        page.wait_for_function(MAP_READY_FOR_LASSO, timeout=60_000)
        assert_no_exception(page)
        screenshot(page, "roads-reloaded")
        page.close()


def test_download_and_upload_a_roadmap_and_a_bad_upload_changes_nothing(page, app_url: str, tmp_path) -> None:
    import json

    from intent_core.roadmap import roadmap_filename
    from intent_core.workspace import SAMPLE_DATA_DIR

    page.goto(f"{app_url}/roads")
    wait_for_app(page)
    page.get_by_text("Location 101 · 8 regions").first.wait_for(timeout=60_000)
    with page.expect_download() as download:
        by_key(page, "rd_download", "button").click()
    assert download.value.suggested_filename == roadmap_filename(101)
    downloaded = json.loads(Path(download.value.path()).read_text())
    shipped = json.loads((SAMPLE_DATA_DIR / roadmap_filename(101)).read_text())
    assert [(r["id"], r["polygon"], r["heading"]) for r in downloaded["roads"]] == [
        (r["id"], r["polygon"], r["heading"]) for r in shipped["roads"]
    ]

    def upload(name: str, content: str) -> None:
        path = tmp_path / name
        path.write_text(content)
        # The page shows the last upload's caption while that run still labels below it: a file
        # set then can be lost to the run it interrupts, so wait until nothing runs, as a user would.
        before = wait_for_app(page)
        page.locator("[class*='st-key-rd_upload_'] input[type=file]").first.set_input_files(str(path))  # hidden: no :visible
        page.locator('[data-testid="stFileChip"]:visible', has_text=name).wait_for(timeout=30_000)
        wait_for_app(page, since=before)

    smaller = {**downloaded, "roads": downloaded["roads"][:5]}
    upload("five.roadmap.json", json.dumps(smaller))
    page.get_by_text("Loaded five.roadmap.json; save to keep it.").wait_for(timeout=30_000)
    page.get_by_text("Location 101 · 5 regions").first.wait_for(timeout=30_000)

    upload("other.roadmap.json", json.dumps({**downloaded, "locationId": 102}))
    page.get_by_text("Upload refused, the current roadmap is unchanged: other.roadmap.json is for location 102, not 101.").wait_for(
        timeout=30_000
    )
    upload("broken.roadmap.json", '{"format": "intent-roadmap/1", "roads": [')
    refused = page.get_by_text("Upload refused, the current roadmap is unchanged: broken.roadmap.json", exact=False).first
    refused.wait_for(timeout=30_000)
    page.get_by_text("Location 101 · 5 regions").first.wait_for(timeout=30_000)
    # The reason stays beside the refused file through a rerun of another cause (a region picked).
    _choose(page, "rd_region", downloaded["roads"][1]["id"])
    assert refused.is_visible()
    assert_no_exception(page)


def _choose(page, key: str, option: str) -> None:
    """Pick ``option`` in the selectbox ``key``, opening its list until it shows (a click that
    lands while the page is drawn opens none)."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeoutError

    if by_key(page, key, "input").first.input_value() == option:
        return  # already chosen: picking it again reruns nothing
    choice = page.get_by_role("option", name=option, exact=True)
    for _ in range(3):
        by_key(page, key).click()
        try:
            choice.wait_for(timeout=10_000)
            break
        except PlaywrightTimeoutError:
            page.keyboard.press("Escape")
    before = script_runs(page)
    choice.click(timeout=10_000)
    wait_for_app(page, since=before)


def _form_value(page, box: str) -> float:
    """The value shown in the region form's box ``box`` (rd_lo or rd_hi), whatever its version."""
    return float(page.locator(f"[class*='st-key-{box}_N_in_v'] input:visible").first.input_value())


def test_start_from_the_map_gives_the_region_form_the_maps_values(browser, tmp_path) -> None:
    """#29's flow: N_in picked on the hand-drawn roadmap and a value typed, Start from the map,
    Apply, Save: the saved JSON holds the map's heading. An upload, then Revert: the uploader is
    empty again."""
    import json

    from intent_core.data.map_roadmap import roadmap_for_location
    from intent_core.roadmap import roadmap_filename
    from intent_core.workspace import SAMPLE_DATA_DIR

    made = roadmap_for_location(SAMPLE_DATA_DIR, 101)[0].road("N_in").heading
    hand = json.loads((SAMPLE_DATA_DIR / roadmap_filename(101)).read_text())
    hand_heading = next(road["heading"] for road in hand["roads"] if road["id"] == "N_in")
    assert [made.lo_deg, made.hi_deg] != hand_heading
    with private_app(tmp_path) as url:
        page = browser.new_page(viewport={"width": 1500, "height": 1900})
        page.goto(f"{url}/roads")
        wait_for_app(page)
        page.get_by_text("Location 101 · 8 regions").first.wait_for(timeout=60_000)
        _choose(page, "rd_region", "N_in")
        page.wait_for_function("() => !!document.querySelector(\"[class*='st-key-rd_lo_N_in_v'] input\")", timeout=30_000)
        assert _form_value(page, "rd_lo") == hand_heading[0]
        box = page.locator("[class*='st-key-rd_lo_N_in_v'] input:visible").first
        box.fill("123")
        before = script_runs(page)
        box.press("Tab")
        wait_for_app(page, since=before)

        before = script_runs(page)
        by_key(page, "rd_from_map", "button").click()
        page.get_by_text("Started from location101.osm").first.wait_for(timeout=60_000)
        wait_for_app(page, since=before)
        assert (_form_value(page, "rd_lo"), _form_value(page, "rd_hi")) == (made.lo_deg, made.hi_deg)

        before = script_runs(page)
        by_key(page, "rd_apply", "button").click()
        wait_for_app(page, since=before)
        before = script_runs(page)
        by_key(page, "rd_save", "button").click()
        page.get_by_text("Saved to").first.wait_for(timeout=30_000)
        wait_for_app(page, since=before)
        saved_file = tmp_path / "roadmaps" / "ind" / roadmap_filename(101)
        saved = json.loads(saved_file.read_text())
        assert next(road["heading"] for road in saved["roads"] if road["id"] == "N_in") == [made.lo_deg, made.hi_deg]
        caption = page.get_by_text("Location 101 · 8 regions").first.inner_text()
        assert str(saved_file) in caption and "unsaved changes" not in caption

        upload = tmp_path / "five.roadmap.json"
        upload.write_text(json.dumps({**saved, "roads": saved["roads"][:5]}))
        before = script_runs(page)
        page.locator("[class*='st-key-rd_upload_'] input[type=file]").first.set_input_files(str(upload))
        page.get_by_text("Location 101 · 5 regions").first.wait_for(timeout=30_000)
        wait_for_app(page, since=before)
        assert page.locator('[data-testid="stFileChip"]:visible').count() == 1
        before = script_runs(page)
        by_key(page, "rd_revert", "button").click()
        page.get_by_text("Location 101 · 8 regions").first.wait_for(timeout=30_000)
        wait_for_app(page, since=before)
        page.wait_for_function("() => !document.querySelector('[data-testid=\"stFileChip\"]')", timeout=30_000)
        # Uploaded again and saved: the uploader lets go of the file, and of its note.
        before = script_runs(page)
        page.locator("[class*='st-key-rd_upload_'] input[type=file]").first.set_input_files(str(upload))
        page.get_by_text("Location 101 · 5 regions").first.wait_for(timeout=30_000)
        page.get_by_text("Loaded five.roadmap.json; save to keep it.").wait_for(timeout=30_000)
        before = wait_for_app(page, since=before)
        by_key(page, "rd_save", "button").click()
        wait_for_app(page, since=before)  # the run drawn after the save, not a moment within it
        page.wait_for_function("() => !document.querySelector('[data-testid=\"stFileChip\"]')", timeout=30_000)
        assert page.get_by_text("Loaded five.roadmap.json; save to keep it.").count() == 0
        assert [road["id"] for road in json.loads(saved_file.read_text())["roads"]] == [road["id"] for road in saved["roads"][:5]]
        assert_no_exception(page)
        page.close()
