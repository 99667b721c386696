"""Playback in a real browser: the browser player animates smoothly, keeps its size, takes clicks
and keys while it plays, and every page opens cleanly."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from playwright.sync_api import expect

from intent_core.workspace import REPO_ROOT, SAMPLE_DATA_DIR
from tests.browser.conftest import assert_no_exception, screenshot, settled_boxes, wait_for_app

pytestmark = pytest.mark.browser
PLAYER = '[data-player="root"]'
MIN_DISPLAYED_FPS = 25.0
RECORDING_FRAMES_PER_S = 25.0
RATE_TOLERANCE = 0.2
CLOCK_AND_FRAME = f"() => [performance.now(), Number(document.querySelector('{PLAYER}').dataset.frame)]"

# Counts, in the page, the animation frames whose picture changed: each requestAnimationFrame the
# map canvas is scaled down to 96x64 and compared with the last one (apart from the player's code).
COUNT_CHANGED_FRAMES = """async (seconds) => {
    const canvas = document.querySelector('[data-player="map"]');
    const probe = document.createElement('canvas');
    probe.width = 96; probe.height = 64;
    const context = probe.getContext('2d', {willReadFrequently: true});
    let last = null, changed = 0;
    const start = performance.now();
    await new Promise((done) => {
        const step = (now) => {
            context.drawImage(canvas, 0, 0, 96, 64);
            const pixels = context.getImageData(0, 0, 96, 64).data;
            let sum = 0;
            for (let i = 0; i < pixels.length; i += 3) { sum = (sum * 31 + pixels[i]) % 1000000007; }
            if (last !== null && sum !== last) { changed += 1; }
            last = sum;
            if (now - start < seconds * 1000) { requestAnimationFrame(step); } else { done(); }
        };
        requestAnimationFrame(step);
    });
    return changed / ((performance.now() - start) / 1000);
}"""


def _player_frame(page) -> int:
    return int(page.locator(PLAYER).get_attribute("data-frame"))


def _open_player(page, url: str, timeout_ms: int = 60_000) -> None:
    """Open ``url`` and wait until the player has drawn its first frame (the benchmarks use it too)."""
    page.goto(url)
    wait_for_app(page)
    page.wait_for_function(f"() => Number(document.querySelector('{PLAYER}')?.dataset.draws) > 0", timeout=timeout_ms)


def test_pages_open_without_exceptions(page, app_url: str) -> None:
    for path, title in (("", "Playback"), ("recordings", "Recordings")):
        page.goto(f"{app_url}/{path}")
        wait_for_app(page)
        page.get_by_role("heading", name=title).wait_for(timeout=60_000)
        assert_no_exception(page)
        assert page.title() == f"{title} · INTENT Studio", "each tab says which page it holds"
        assert page.get_by_role("button", name="Deploy").count() == 0, "no Deploy button on a local tool"
        screenshot(page, title.lower())


def test_play_keys_and_a_vehicle_clicked_while_playing(page, app_url: str) -> None:
    _open_player(page, app_url)
    page.keyboard.press("ArrowRight")
    page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.frame === '1'")
    (paused_box,) = settled_boxes(page, ['[data-player="stage"]'])
    page.keyboard.press("Space")
    page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.playing === 'true'")
    started_ms, started_frame = page.evaluate(CLOCK_AND_FRAME)
    fps = page.evaluate(COUNT_CHANGED_FRAMES, 3)
    ended_ms, ended_frame = page.evaluate(CLOCK_AND_FRAME)
    (playing_box,) = settled_boxes(page, ['[data-player="stage"]'])
    for key in ("x", "y", "width", "height"):
        assert abs(playing_box[key] - paused_box[key]) <= 0.02 * max(paused_box["width"], paused_box["height"]), key
    assert fps >= MIN_DISPLAYED_FPS, f"{fps:.1f} displayed frames/s"
    # At x1 the recording advances at its own 25 frames/s of the browser's clock (measured, not assumed).
    rate = (ended_frame - started_frame) / ((ended_ms - started_ms) / 1000)
    assert abs(rate - RECORDING_FRAMES_PER_S) <= RATE_TOLERANCE * RECORDING_FRAMES_PER_S, f"{rate:.1f} recording frames/s at x1"

    # Click the slowest car where the player draws it, while it plays (slowed to x0.5 first, so
    # it moves little between finding it and the click).
    page.evaluate(f"() => {{ const p = document.querySelector('{PLAYER}').__player; p.state.speed = 0.5; p.anchor(); }}")
    target = page.evaluate(
        """() => {
            const root = document.querySelector('[data-player="root"]');
            const player = root.__player, w = player.window;
            const index = w.frames.indexOf(player.shownFrame());
            let best = null;
            for (let row = w.offsets[index]; row < w.offsets[index + 1]; row++) {
                if (w.length[row] > 0 && w.types[w.type[row]] === 'car' && (best === null || w.speed[row] < w.speed[best])) { best = row; }
            }
            if (best === null) { return null; }
            const box = player.canvas.getBoundingClientRect();
            const [u, v] = player.toPx(w.x[best], w.y[best]);
            return {x: box.left + u / player.ratio, y: box.top + v / player.ratio, track: w.track[best], speed: w.speed[best]};
        }"""
    )
    assert target is not None, "a car on the map"
    page.mouse.click(target["x"], target["y"])
    # Ringed at once, in the browser: the next animation frame marks it, long before the server.
    page.wait_for_function(
        f"(track) => document.querySelector('{PLAYER}').dataset.selected === track", arg=str(target["track"]), timeout=1_000
    )
    page.get_by_text(f"Track {target['track']}", exact=True).first.wait_for(timeout=30_000)
    page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.strip === '{target['track']}'", timeout=30_000)
    assert page.locator(PLAYER).get_attribute("data-playing") == "true", "the click did not stop playback"
    screenshot(page, "playback-clicked-while-playing")
    page.keyboard.press("Space")
    page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.playing === 'false'")
    paused_at = _player_frame(page)
    page.get_by_text("speed (m/s)").first.wait_for(timeout=30_000)
    assert page.locator('[data-testid="stPlotlyChart"]').count() >= 1, "the selected track's time series"
    assert_no_exception(page)
    assert _player_frame(page) == paused_at, "paused means paused"

    # A seek far outside the loaded stretch: the page sends the stretch around the frame asked for.
    scrubber = page.locator('[data-player="scrubber"]')
    scrubber.evaluate(
        "(range) => { range.value = '2000'; range.dispatchEvent(new Event('input')); range.dispatchEvent(new Event('change')); }"
    )
    page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.frame === '2000'", timeout=30_000)
    status = page.locator('[data-player="status"]')
    expect(status).to_have_text(re.compile(r"^frame 2000 / 3749 · 1:20\.00 · \d+ agents · paused ×0\.5$"), timeout=30_000)


def test_space_toggles_on_the_first_press_while_a_training_job_runs(page, app_url: str, tmp_path) -> None:
    """Twenty presses, each must toggle at once, while a training run keeps both cores busy."""
    training = subprocess.Popen(
        [sys.executable, "-m", "intent_core", "train", "--data", str(SAMPLE_DATA_DIR), "--train", "1,2", "--test", "3",
         "--epochs", "50", "--out", str(tmp_path / "busy-model")],
        cwd=REPO_ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        _open_player(page, app_url)
        for press in range(20):
            before = page.locator(PLAYER).get_attribute("data-playing")
            page.keyboard.press("Space")
            after = page.evaluate(f"() => document.querySelector('{PLAYER}').dataset.playing")
            # The player toggles in the key handler and marks it on its next animation frame.
            page.wait_for_function(f"(before) => document.querySelector('{PLAYER}').dataset.playing !== before", arg=before, timeout=2_000)
            assert after is not None, press
        assert training.poll() is None, "the training job was running the whole time"
    finally:
        training.kill()
        training.wait()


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


def test_on_a_new_server_the_map_comes_first_and_the_arrows_once_it_is_shown(browser, tmp_path) -> None:
    """#31: the model's load waits for the player's report that its first map is drawn (torch's
    imports would hold the server while the map is made); then the arrows come by themselves."""
    from tests.browser.conftest import private_app

    with private_app(tmp_path) as url:
        page = browser.new_page(viewport={"width": 1500, "height": 1000})
        page.goto(url)
        page.wait_for_function(
            f"() => {{ const r = document.querySelector('{PLAYER}'); return r && Number(r.dataset.draws) > 0 && r.__player.agentCount > 0; }}",
            timeout=120_000,
        )
        first = page.evaluate(f"() => Array.from(document.querySelector('{PLAYER}').__player.window.turn)")
        assert first and max(first) < 0, "the first map has its agents and no arrows yet"
        page.wait_for_function(f"() => document.querySelector('{PLAYER}').__player.window.turn.some((t) => t >= 0)", timeout=90_000)
        assert page.evaluate(f"() => document.querySelector('{PLAYER}').__player.shownReported") is True
        expect(page.get_by_text("Loading the model", exact=False)).to_have_count(0, timeout=60_000)
        assert_no_exception(page)
        page.close()


@pytest.mark.parametrize(("width", "height"), [(1600, 1000), (1366, 768)])
def test_the_map_and_its_controls_fit_the_window(browser, app_url: str, width: int, height: int) -> None:
    page = browser.new_page(viewport={"width": width, "height": height})
    try:
        _open_player(page, app_url)
        stage, play = settled_boxes(page, ['[data-player="stage"]', '[data-player-action="play"]'])
        assert stage["y"] + stage["height"] <= height, f"the map ends at {stage['y'] + stage['height']:.0f} px of {height}"
        assert play["y"] >= 0 and play["y"] + play["height"] <= stage["y"], "the controls above the map are in view"
        # No label above the map is cut to "Exclu…" (#29).
        cut = page.evaluate(
            """() => Array.from(document.querySelectorAll('.st-key-pb_excluded *, .st-key-pb_ids *, .st-key-pb_trails *'))
                .filter((e) => e.offsetParent !== null && getComputedStyle(e).textOverflow === 'ellipsis' && e.scrollWidth > e.clientWidth + 1)
                .map((e) => e.innerText)"""
        )
        assert cut == [], f"labels cut at {width}x{height}: {cut}"
    finally:
        page.close()


# Where a paused player draws a given row of the frame it shows, in page pixels.
ROW_ON_PAGE = """(pick) => {
    const player = document.querySelector('[data-player="root"]').__player, w = player.window;
    const index = w.frames.indexOf(player.shownFrame());
    const rows = [];
    for (let row = w.offsets[index]; row < w.offsets[index + 1]; row++) { rows.push(row); }
    const row = pick === 'car' ? rows.find((r) => w.types[w.type[r]] === 'car') : rows[0];
    if (row === undefined) { return null; }
    const box = player.canvas.getBoundingClientRect();
    const [u, v] = player.toPx(w.x[row], w.y[row]);
    return {x: box.left + u / player.ratio, y: box.top + v / player.ratio, track: w.track[row], type: w.types[w.type[row]],
            speed: w.speed[row]};
}"""


def _measured_rate(page, seconds: float) -> float:
    """Recording frames per second of the browser's clock while it plays (measured over ``seconds``)."""
    started_ms, started_frame = page.evaluate(CLOCK_AND_FRAME)
    page.wait_for_function("(until) => performance.now() >= until", arg=started_ms + seconds * 1000, polling=50)
    ended_ms, ended_frame = page.evaluate(CLOCK_AND_FRAME)
    return (ended_frame - started_frame) / ((ended_ms - started_ms) / 1000)


def test_speed_buttons_shift_keys_slider_and_hover(page, app_url: str) -> None:
    _open_player(page, app_url)
    page.evaluate("() => document.activeElement && document.activeElement.blur()")
    page.keyboard.press("Shift+ArrowRight")
    page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.frame === '25'")
    page.keyboard.press("Shift+ArrowLeft")
    page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.frame === '0'")
    page.locator('[data-player-action="fwd25"]').click()
    page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.frame === '25'")

    # The slider: a drag to a frame shows that frame.
    page.locator('[data-player="scrubber"]').evaluate(
        "(range) => { range.value = '600'; range.dispatchEvent(new Event('input')); range.dispatchEvent(new Event('change')); }"
    )
    page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.frame === '600'", timeout=30_000)

    # x4 plays four times as fast as x1, by the browser's clock (over 1 s: 100 frames, inside the
    # stretch the page has sent, so no wait for the server's next one).
    page.locator('[data-player-action="speed"][data-speed="4"]').click()
    page.keyboard.press("Space")
    page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.playing === 'true'")
    rate = _measured_rate(page, 1.0)
    assert abs(rate - 4 * RECORDING_FRAMES_PER_S) <= RATE_TOLERANCE * 4 * RECORDING_FRAMES_PER_S, f"{rate:.1f} frames/s at x4"
    page.keyboard.press("Space")
    page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.playing === 'false'")
    expect(page.locator('[data-player="status"]')).to_have_text(re.compile(r"· paused ×4$"), timeout=10_000)

    # Hover names the agent under the pointer: its track, class and speed.
    target = page.evaluate(ROW_ON_PAGE, "car")
    assert target is not None, "a car in the shown frame"
    page.mouse.move(target["x"], target["y"])
    tip = page.locator('[data-player="tip"]')
    expect(tip).to_be_visible(timeout=5_000)
    expect(tip).to_contain_text(f"track {target['track']} · car · {target['speed']:.1f} m/s")
    assert_no_exception(page)


# Samples, each animation frame for ``seconds``, whether the map is faded (an ancestor's opacity
# below 0.99) and whether any element waits for a rerun (Streamlit's data-stale): (faded, stale, samples).
COUNT_FADED_FRAMES = """async (seconds) => {
    const canvas = document.querySelector('[data-player="map"]');
    let faded = 0, stale = 0, samples = 0;
    const start = performance.now();
    await new Promise((done) => {
        const step = (now) => {
            let opacity = 1;
            for (let node = canvas; node && node !== document.body; node = node.parentElement) {
                opacity *= Number(getComputedStyle(node).opacity);
            }
            samples += 1;
            if (opacity < 0.99) { faded += 1; }
            if (document.querySelector('[data-stale="true"]')) { stale += 1; }
            if (now - start < seconds * 1000) { requestAnimationFrame(step); } else { done(); }
        };
        requestAnimationFrame(step);
    });
    return [faded, stale, samples];
}"""


def test_the_map_never_fades_while_the_next_stretch_comes(page, app_url: str) -> None:
    """#29: at x4 the player asks for a new stretch every few seconds; while the page reruns for
    it, the map stays at full opacity (it did fade to a third in 79 of 101 samples)."""
    _open_player(page, app_url)
    page.locator('[data-player-action="speed"][data-speed="4"]').click()
    page.evaluate("() => document.activeElement && document.activeElement.blur()")
    page.keyboard.press("Space")
    page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.playing === 'true'")
    faded, stale, samples = page.evaluate(COUNT_FADED_FRAMES, 6.0)
    page.keyboard.press("Space")
    assert samples > 30
    assert stale > 0, "a rerun for the next stretch came while sampling (else this test saw nothing)"
    assert faded == 0, f"the map was faded in {faded} of {samples} samples"
    assert_no_exception(page)


def test_a_reload_keeps_the_frame_and_the_track(page, app_url: str) -> None:
    """#29: the address holds what Playback shows: a link opens it, a step writes it, a reload keeps it."""
    _open_player(page, f"{app_url}/?frame=600&track=3")
    page.wait_for_function(
        f"() => {{ const r = document.querySelector('{PLAYER}'); return r.dataset.frame === '600' && r.dataset.selected === '3'; }}",
        timeout=30_000,
    )
    page.locator('[data-player-action="fwd25"]').click()
    page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.frame === '625'")
    page.wait_for_function("() => new URLSearchParams(location.search).get('frame') === '625'", timeout=30_000)
    assert "track=3" in page.url
    page.reload()
    wait_for_app(page)
    page.wait_for_function(
        f"() => {{ const r = document.querySelector('{PLAYER}'); return r && r.dataset.frame === '625' && r.dataset.selected === '3'; }}",
        timeout=60_000,
    )
    assert_no_exception(page)


# Whether any two of the id labels' boxes ({x, y} centres, width, height) overlap.
LABELS_OVERLAP = """(labels) => labels.some((a, i) => labels.slice(i + 1).some((b) =>
    Math.abs(a.x - b.x) * 2 < a.width + b.width && Math.abs(a.y - b.y) * 2 < a.height + b.height))"""


def test_id_labels_never_draw_over_each_other(page, app_url: str) -> None:
    """#29: ids of queued vehicles were drawn on top of each other."""
    _open_player(page, f"{app_url}/?frame=600")
    page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.frame === '600'", timeout=30_000)
    shown = page.evaluate(
        f"""() => {{ const p = document.querySelector('{PLAYER}').__player, w = p.window, i = w.frames.indexOf(p.shownFrame());
            return Array.from(w.track.slice(w.offsets[i], w.offsets[i + 1])); }}"""
    )
    last = max(shown)  # placed last of all unless it is selected
    _open_player(page, f"{app_url}/?frame=600&track={last}")
    page.wait_for_function(f"(t) => document.querySelector('{PLAYER}').dataset.selected === t", arg=str(last), timeout=30_000)
    # Four agents 2 px apart and one alone: the crowd's labels go around them, the lone one above.
    spots = page.evaluate(
        f"""() => document.querySelector('{PLAYER}').__player.constructor.placeLabels(
            [[100, 100], [102, 100], [104, 100], [106, 100], [300, 300]], [14, 14, 14, 14, 7], 12, 14)"""
    )
    assert spots[4] == [300, 286], "a lone agent's id goes right above it"
    boxes = [{"x": s[0], "y": s[1], "width": w + 2, "height": 14} for s, w in zip(spots, [14, 14, 14, 14, 7], strict=True) if s]
    assert len(boxes) >= 4, f"the crowd's first ids find spots around it: {spots}"
    assert not page.evaluate(LABELS_OVERLAP, boxes), spots
    # On the map: the ids drawn at this frame, the selected one among them, none over another.
    drawn = page.evaluate(f"() => document.querySelector('{PLAYER}').__player.labels")
    assert any(label["track"] == last for label in drawn), "the selected agent's id is always drawn"
    assert len(drawn) >= 5 and not page.evaluate(LABELS_OVERLAP, drawn), drawn
    assert_no_exception(page)
