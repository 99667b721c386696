"""Playback smoothness in a real browser: map updates per second and server time per update.

Run: ``.venv/bin/python -m benchmarks.bench_playback_browser [--scale 10] [--seconds 10]``. It
generates a busy recording (about 60 agents on screen), serves the app on a loopback port, plays
it in headless Chromium, and counts the map updates the browser shows. Targets: at least 10
updates/s sustained with 60 agents, and at most 30 ms of server time per update. The baseline in
the same run is the recording's own rate (25 frames/s at x1).
"""

from __future__ import annotations

import argparse
import re
import statistics
import tempfile
import time
from pathlib import Path

from intent_core.sample import generate_sample
from intent_core.sample.geometry import CROSSING_101
from tests.browser.conftest import CHROMIUM_FLAGS, start_streamlit, wait_for_app

CAPTION = re.compile(r"frame (\d+) / \d+ · [\d:.]+ · (\d+) agents · \w+ ×[\d.]+ · update (\d+) · server (\d+) ms")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--scale", type=float, default=15.0, help="traffic scale of the generated recording")
    parser.add_argument("--seconds", type=float, default=10.0, help="measuring time")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as scratch:
        data, workspace = Path(scratch) / "data", Path(scratch) / "workspace"
        workspace.mkdir()
        generate_sample(data, locations=(CROSSING_101,), recordings_per_location=1, duration_s=120.0, traffic_scale=args.scale)
        process, url = start_streamlit(workspace, ["--data", str(data)])
        try:
            with sync_playwright() as playwright:
                browser = playwright.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_FLAGS)
                page = browser.new_page(viewport={"width": 1500, "height": 1100})
                page.goto(url)
                wait_for_app(page)
                page.locator('[data-testid="stPlotlyChart"]').first.wait_for(timeout=60_000)
                page.evaluate("""() => {
                    window._captions = [];
                    new MutationObserver(() => {
                        const caption = [...document.querySelectorAll('[data-testid="stCaptionContainer"]')]
                            .map(e => e.innerText).find(t => t.startsWith('frame '));
                        if (caption && caption !== window._last) { window._last = caption; window._captions.push([performance.now(), caption]); }
                    }).observe(document.body, {subtree: true, childList: true, characterData: true});
                }""")
                page.get_by_role("button", name="Play").click()
                time.sleep(2.0)  # warm-up: model, caches, first frames
                page.evaluate("() => { window._captions = []; }")
                time.sleep(args.seconds)
                captions = page.evaluate("() => window._captions")
                browser.close()
        finally:
            process.terminate()
    parsed = [(stamp, CAPTION.search(text)) for stamp, text in captions]
    parsed = [(stamp, match) for stamp, match in parsed if match]
    if len(parsed) < 2:
        raise SystemExit(f"too few map updates observed: {captions[:3]}")
    span_s = (parsed[-1][0] - parsed[0][0]) / 1000
    frames = [int(m.group(1)) for _, m in parsed]
    agents = [int(m.group(2)) for _, m in parsed]
    updates = [int(m.group(3)) for _, m in parsed]
    server_ms = [int(m.group(4)) for _, m in parsed]
    # Every update the server sends carries its number: count the ones the browser showed.
    updates_per_s = (updates[-1] - updates[0]) / span_s
    print(f"recording: traffic scale {args.scale:g}, agents on screen median {statistics.median(agents):.0f} (max {max(agents)})")
    print(f"map updates in the browser: {updates_per_s:5.1f} /s over {span_s:.1f} s  (target >= 10)")
    print(f"recording frames advanced: {(frames[-1] - frames[0]) / span_s:5.1f} /s  (real time at x1: 25)")
    print(
        f"server time per update: median {statistics.median(server_ms):.0f} ms, p90 {sorted(server_ms)[int(0.9 * len(server_ms))]} ms  (target <= 30)"
    )


if __name__ == "__main__":
    main()
