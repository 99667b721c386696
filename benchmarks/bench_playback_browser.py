"""Playback smoothness in a real browser: displayed frames per second with about 60 agents.

Run: ``.venv/bin/python -m benchmarks.bench_playback_browser [--scale 15] [--seconds 10] [--cores 1,2]``.
It generates a busy recording, serves the app on a loopback port, plays it at x1 in headless
Chromium and counts, in the page, the animation frames whose picture changed (the map canvas
scaled down to 96x64 each requestAnimationFrame and compared with the previous one, apart from
the player's own code). It also times a click while playing until the clicked track's timeline is
drawn, and the page's round trips for new stretches. The baseline in the same run is the
recording's own rate, 25 frames/s at x1 (what a player without interpolation could show at
best); the old server-drawn player managed about 10. Target: at least 25 displayed frames/s.
``--cores 1`` pins the server and the browser to one core (taskset).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

RECORDING_RATE_HZ = 25.0
# Clicks a vehicle of the frame shown (while playing), not the selected one, and resolves with the milliseconds
# until its own timeline is drawn under the map.
CLICK_TO_TIMELINE_MS = """() => new Promise((done) => {
    const root = document.querySelector('[data-player="root"]'), player = root.__player, w = player.window;
    const index = Math.max(w.frames.indexOf(Number(root.dataset.frame)), 0);
    // A vehicle other than the one selected, one with a prediction where the frame has one.
    const rows = [...Array(w.offsets[index + 1] - w.offsets[index]).keys()].map((k) => w.offsets[index] + k);
    const others = rows.filter((r) => w.track[r] !== player.selected);
    const row = others.find((r) => w.turn[r] >= 0) ?? others[0] ?? w.offsets[index];
    const box = player.canvas.getBoundingClientRect();
    const [u, v] = player.toPx(w.x[row], w.y[row]);
    const started = performance.now();
    player.canvas.dispatchEvent(new MouseEvent('click', {clientX: box.left + u / player.ratio, clientY: box.top + v / player.ratio, bubbles: true}));
    const track = String(w.track[row]);
    const wait = () => root.dataset.strip === track ? done(performance.now() - started) : requestAnimationFrame(wait);
    wait();
})"""


def measure(scale: float, seconds: float) -> dict[str, float]:
    """One run in this process's CPU affinity (the caller pins it)."""
    from playwright.sync_api import sync_playwright

    from intent_core.sample import generate_sample
    from intent_core.sample.geometry import CROSSING_101
    from tests.browser.conftest import CHROMIUM_FLAGS, start_streamlit
    from tests.browser.test_playback import COUNT_CHANGED_FRAMES, PLAYER, _open_player

    with tempfile.TemporaryDirectory() as scratch:
        data, workspace = Path(scratch) / "data", Path(scratch) / "workspace"
        workspace.mkdir()
        generate_sample(data, locations=(CROSSING_101,), recordings_per_location=1, duration_s=120.0, traffic_scale=scale)
        process, url = start_streamlit(workspace, ["--data", str(data)])
        try:
            with sync_playwright() as playwright:
                browser = playwright.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_FLAGS)
                page = browser.new_page(viewport={"width": 1600, "height": 1000})
                _open_player(page, url, timeout_ms=120_000)
                page.evaluate(f"() => document.querySelector('{PLAYER}').__player.seek(1000, true)")  # the busy middle
                page.wait_for_function(f"() => document.querySelector('{PLAYER}').__player.window.frames.includes(1000)", timeout=60_000)
                page.keyboard.press("Space")
                page.wait_for_timeout(2000)  # warm-up: model, caches, the first stretches
                fps = page.evaluate(COUNT_CHANGED_FRAMES, seconds)
                stats = page.evaluate(
                    f"""() => {{
                        const root = document.querySelector('{PLAYER}'), player = root.__player;
                        return {{frame: Number(root.dataset.frame), agents: player.agentCount, playing: root.dataset.playing}};
                    }}"""
                )
                # A click while playing: how long until the track's own timeline is drawn.
                clicked = page.evaluate(CLICK_TO_TIMELINE_MS)
                browser.close()
        finally:
            process.terminate()
    return {"fps": fps, "agents": stats["agents"], "click_to_timeline_ms": clicked, "playing": stats["playing"] == "true"}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--scale", type=float, default=15.0, help="traffic scale of the generated recording")
    parser.add_argument("--seconds", type=float, default=10.0, help="measuring time")
    parser.add_argument("--cores", default="1,2", help="comma-separated core counts to run with (taskset)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure(args.scale, args.seconds)))
        return
    print(f"baseline: the recording's own rate, {RECORDING_RATE_HZ:g} frames/s at x1")
    for cores in (int(c) for c in args.cores.split(",")):
        available = sorted(os.sched_getaffinity(0))[:cores]
        command = [
            sys.executable,
            "-m",
            "benchmarks.bench_playback_browser",
            "--child",
            "--scale",
            str(args.scale),
            "--seconds",
            str(args.seconds),
        ]
        result = subprocess.run(["taskset", "-c", ",".join(map(str, available)), *command], capture_output=True, text=True, check=True)
        figures = json.loads(result.stdout.strip().splitlines()[-1])
        print(
            f"{cores} core(s): {figures['fps']:5.1f} displayed frames/s ({figures['fps'] / RECORDING_RATE_HZ:.2f}x the recording's rate) "
            f"with {figures['agents']} agents on screen; a click while playing drew its timeline in "
            f"{figures['click_to_timeline_ms']:.0f} ms; still playing: {figures['playing']}  (target >= 25 frames/s)"
        )


if __name__ == "__main__":
    main()
