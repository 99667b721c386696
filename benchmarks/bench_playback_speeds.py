"""Playback at every speed in a real browser, beside a busy process (#29's targets).

Run: ``.venv/bin/python -m benchmarks.bench_playback_speeds [--seconds 8] [--busy 1]``.

It serves the app on the bundled sample with the shipped model, opens Playback in headless
Chromium (1600x1000), and for each speed x1 to x8: starts playing from frame 200, waits
``--warmup`` seconds, then over ``--seconds`` counts the recording frames the player passed per
second of wall time. The baseline in the same run is the nominal rate, 25 frames/s times the speed;
the ratio is printed (target >= 0.9). It also counts the animation frames in which the map was
faded (target 0), the longest hold of the frame (a stall), and at x1 and x8 the time from each of
``--clicks`` clicks on a vehicle to its timeline being drawn (target <= 1 s). Each of those clicks is
made while playing: a click that found the recording at its end (paused, so the charts under the map
came too) was counted as a playing one before, and made x8's worst click look 2-3 s. The same clicks
while paused are printed one by one after them (no target). ``--busy N`` keeps N other processes
spinning on the CPU meanwhile (the issue's case: a user's machine is never idle).
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

RECORDING_RATE_HZ = 25.0
SPEEDS = (1, 2, 4, 8)
CLICK_MARGIN_S = 3.0  # wall seconds of playing left before the end that a click needs (its round trip)

# Back to frame 200 while playing when fewer than ``margin`` frames are left to the end (true then).
PLAY_ON_FROM_200 = """(margin) => {
    const root = document.querySelector('[data-player="root"]'), player = root.__player;
    if (player.data.numFrames - 1 - Number(root.dataset.frame) >= margin) { return false; }
    player.seek(200, true);
    return true;
}"""
# The click (``CLICK_TO_TIMELINE_MS``, passed as its source) and whether the player was playing then.
CLICK_WHILE_PLAYING = """async (click) => {
    const playing = document.querySelector('[data-player="root"]').dataset.playing === 'true';
    return [await eval(click)(), playing];
}"""

# Over ``seconds``, each animation frame: the player's frame, whether the map is faded, the wall time.
SAMPLE_PLAYING = """async (seconds) => {
    const root = document.querySelector('[data-player="root"]');
    const canvas = document.querySelector('[data-player="map"]');
    const frames = [], times = [];
    let faded = 0;
    const start = performance.now();
    await new Promise((done) => {
        const step = (now) => {
            let opacity = 1;
            for (let node = canvas; node && node !== document.body; node = node.parentElement) {
                opacity *= Number(getComputedStyle(node).opacity);
            }
            if (opacity < 0.99) { faded += 1; }
            frames.push(Number(root.dataset.frame)); times.push(now);
            if (now - start < seconds * 1000) { requestAnimationFrame(step); } else { done(); }
        };
        requestAnimationFrame(step);
    });
    let hold = 0, since = times[0];
    for (let i = 1; i < frames.length; i++) {
        if (frames[i] !== frames[i - 1]) { since = times[i]; } else { hold = Math.max(hold, times[i] - since); }
    }
    return {passed: frames[frames.length - 1] - frames[0], wall_s: (times[times.length - 1] - times[0]) / 1000,
            faded, samples: frames.length, longest_hold_ms: hold};
}"""


def _spin(stop_at: float) -> None:
    while time.monotonic() < stop_at:
        pass


@contextmanager
def beside_busy(count: int) -> Iterator[None]:
    """Run the block beside ``count`` processes spinning on a core each (a machine is never idle)."""
    context = multiprocessing.get_context("spawn")
    busy = [context.Process(target=_spin, args=(time.monotonic() + 3600,), daemon=True) for _ in range(count)]
    for process in busy:
        process.start()
    try:
        yield
    finally:
        for process in busy:
            process.terminate()


def main() -> None:
    """Print the ratio to the nominal rate, the faded samples and the longest hold per speed."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=8.0, help="measuring time per speed")
    parser.add_argument("--warmup", type=float, default=2.0, help="seconds played before measuring")
    parser.add_argument("--busy", type=int, default=1, help="CPU-bound processes running meanwhile")
    parser.add_argument("--clicks", type=int, default=16, help="clicks on vehicles per speed (x1 and x8)")
    args = parser.parse_args()

    from playwright.sync_api import sync_playwright

    from benchmarks.bench_playback_browser import CLICK_TO_TIMELINE_MS
    from tests.browser.conftest import CHROMIUM_FLAGS, start_streamlit, stop
    from tests.browser.test_playback import PLAYER, _open_player

    busy = [multiprocessing.Process(target=_spin, args=(time.monotonic() + 3600,), daemon=True) for _ in range(max(0, args.busy))]
    for process in busy:
        process.start()
    print(f"baseline: the nominal rate, {RECORDING_RATE_HZ:g} recording frames/s x the speed; {args.busy} busy process(es) beside")
    print(f"{'speed':>6} {'frames/s':>9} {'nominal':>8} {'ratio':>6} {'faded':>10} {'longest hold':>13}")
    try:
        with tempfile.TemporaryDirectory() as scratch:
            server, url = start_streamlit(Path(scratch))
            try:
                with sync_playwright() as playwright:
                    browser = playwright.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_FLAGS)
                    page = browser.new_page(viewport={"width": 1600, "height": 1000})
                    _open_player(page, url, timeout_ms=120_000)
                    for speed in SPEEDS:
                        page.evaluate(f"() => document.querySelector('{PLAYER}').__player.seek(200, true)")
                        page.wait_for_function(f"() => document.querySelector('{PLAYER}').dataset.frame === '200'", timeout=60_000)
                        page.locator(f'[data-player-action="speed"][data-speed="{speed}"]').click()
                        page.evaluate("() => document.activeElement && document.activeElement.blur()")
                        page.keyboard.press("Space")
                        page.wait_for_timeout(int(args.warmup * 1000))
                        figures = page.evaluate(SAMPLE_PLAYING, args.seconds)
                        page.keyboard.press("Space")
                        rate = figures["passed"] / figures["wall_s"]
                        nominal = RECORDING_RATE_HZ * speed
                        print(
                            f"{'x' + str(speed):>6} {rate:>9.1f} {nominal:>8.0f} {rate / nominal:>6.2f} "
                            f"{figures['faded']:>4}/{figures['samples']:<5} {figures['longest_hold_ms']:>10.0f} ms"
                        )
                    # Clicks on vehicles while playing, at x1 and x8: until each one's timeline is drawn.
                    # Each click is made while playing: near the end the player stops (and draws the
                    # paused charts), so it is sent back to frame 200 first.
                    for speed in (1, 8):
                        page.evaluate(f"() => document.querySelector('{PLAYER}').__player.seek(200, true)")
                        page.locator(f'[data-player-action="speed"][data-speed="{speed}"]').click()
                        page.evaluate("() => document.activeElement && document.activeElement.blur()")
                        page.keyboard.press("Space")
                        page.wait_for_timeout(1500)
                        clicks = []
                        for _ in range(args.clicks):
                            if page.evaluate(PLAY_ON_FROM_200, CLICK_MARGIN_S * RECORDING_RATE_HZ * speed):
                                page.wait_for_timeout(1500)  # its stretch comes before the click
                            clicked_ms, playing = page.evaluate(CLICK_WHILE_PLAYING, CLICK_TO_TIMELINE_MS)
                            assert playing, "a click meant for a playing player found it paused"
                            clicks.append(clicked_ms)
                            page.wait_for_timeout(700)
                        page.keyboard.press("Space")
                        print(
                            f"{args.clicks} clicks on vehicles while playing at x{speed}: timeline drawn in median "
                            f"{statistics.median(clicks):.0f} ms, worst {max(clicks):.0f} ms (target <= 1000 ms)"
                        )
                    # Paused, the charts under the map come too; the first of them loads their library
                    # (no target in #29: printed so that a user's paused clicks are seen as well).
                    page.evaluate(f"() => document.querySelector('{PLAYER}').__player.seek(1000, true)")
                    page.wait_for_function(
                        f"() => document.querySelector('{PLAYER}').__player.window.frames.includes(1000)", timeout=60_000
                    )
                    paused = []
                    for _ in range(args.clicks):
                        paused.append(page.evaluate(CLICK_TO_TIMELINE_MS))
                        page.wait_for_timeout(700)
                    print(f"{args.clicks} clicks on vehicles while paused: timeline drawn in {', '.join(f'{ms:.0f}' for ms in paused)} ms")
                    browser.close()
            finally:
                stop(server)
    finally:
        for process in busy:
            process.terminate()


if __name__ == "__main__":
    main()
