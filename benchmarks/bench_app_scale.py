"""The app on a big recording, in a real browser: cold open to the first map, and the server's memory.

Run: ``.venv/bin/python -m benchmarks.bench_app_scale [--rows 4000000] [--data FOLDER]``.

It writes a tiled recording of ``--rows`` rows, 18 copies of sample recording 01 at once (about
130 agents a frame, like a busy junction; or uses ``--data``, a folder holding ``01_*.csv`` of
location 101), serves the app on it with an empty workspace and opens Playback in
headless Chromium:

- **cold open**: from asking for the page until the player has drawn the map with its agents
  (goal, #31: at most 3 s on the sample, 6 s at 4M rows), on a new server with an empty
  workspace (parse, check, cache, label, scene), and until the model's arrows follow;
- **open from the disk cache**: the same on a second new server that finds the workspace's
  caches, the recording's and its labels' (goal: at most 1.5 s on the sample, 3 s at 4M rows);
- **open from the server's memory**: a second tab on the same server;
- **returning browser**: a new server with the workspace's caches, at the address the browser
  opened the app at before, so its HTTP cache holds Streamlit's scripts (content-hashed, served
  ``immutable``; a cache is per address, and the app serves at one): a user reopening the app
  the day after. Every other case is a browser's first visit to its address, which fetches about
  100 scripts from the server;
- **server memory**: the server process's resident memory and its peak after visiting every page
  with the recording open (goal at 4M rows: at most 1.2 GB).

The baselines printed beside the open times: ``pandas.read_csv`` of the tracks file alone, and
Streamlit's empty page (a one-line app on a server of its own, opened in new tabs: what any
Streamlit page costs on the machine, so the open times also read as multiples of it).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PAGES = ("", "roads", "review", "models", "recordings")
PLAYER = '[data-player="root"]'
VIEWPORT = {"width": 1600, "height": 1000}


def _memory_mb(pid: int) -> tuple[float, float]:
    """Resident and peak resident memory of process ``pid`` in MB (Linux /proc)."""
    fields = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        name, _, value = line.partition(":")
        fields[name] = value
    return int(fields["VmRSS"].split()[0]) / 1024, int(fields["VmHWM"].split()[0]) / 1024


def _open_playback(browser, url: str, context=None) -> tuple[float, float, float]:
    """Seconds from asking for Playback until Streamlit's page shell is up (the baseline: what any
    Streamlit app costs), until the player has drawn the map and its agents, and until the model's
    arrows are on them (the map comes first, #31). The next case starts after the arrows, so it
    never shares the machine with this one's model work."""
    from tests.browser.conftest import wait_for_app

    page = context.new_page() if context is not None else browser.new_page(viewport=VIEWPORT)
    started = time.perf_counter()
    page.goto(url)
    page.wait_for_selector('[data-testid="stApp"]', timeout=300_000)
    shell_s = time.perf_counter() - started
    page.wait_for_function(
        f"() => {{ const r = document.querySelector('{PLAYER}'); return r && Number(r.dataset.draws) > 0 && r.__player.agentCount > 0; }}",
        timeout=300_000,
    )
    seconds = time.perf_counter() - started
    page.wait_for_function(
        f"() => {{ const p = document.querySelector('{PLAYER}')?.__player; return !!p?.window?.turn?.some((t) => t >= 0); }}",
        timeout=300_000,
    )
    arrows_s = time.perf_counter() - started
    wait_for_app(page, timeout_ms=300_000)
    page.close()
    return shell_s, seconds, arrows_s


EMPTY_PAGE_TEXT = "An empty Streamlit page."
EMPTY_PAGE_OPENS = 5


def _empty_page_seconds(browser, scratch: Path) -> list[float]:
    """Seconds from asking for a one-line Streamlit app until its line shows, one new tab each
    time on one new server: what any Streamlit page costs on this machine, the baseline."""
    from tests.browser.conftest import start_streamlit, stop

    script = scratch / "empty_page.py"
    script.write_text(f"import streamlit as st\n\nst.write({EMPTY_PAGE_TEXT!r})\n")
    process, url = start_streamlit(scratch, script=script)
    seconds = []
    try:
        for _ in range(EMPTY_PAGE_OPENS):
            page = browser.new_page(viewport=VIEWPORT)
            started = time.perf_counter()
            page.goto(url)
            page.get_by_text(EMPTY_PAGE_TEXT).wait_for(timeout=300_000)
            seconds.append(time.perf_counter() - started)
            page.close()
    finally:
        stop(process)
    return seconds


def _visit_pages(browser, url: str, pid: int) -> list[tuple[str, float, float]]:
    from tests.browser.conftest import assert_no_exception, wait_for_app

    page = browser.new_page(viewport=VIEWPORT)
    memory = []
    for name in PAGES:
        page.goto(f"{url}/{name}")
        wait_for_app(page, timeout_ms=300_000)
        page.wait_for_timeout(500)  # a fragment's first run comes just after the script's
        wait_for_app(page, timeout_ms=300_000)
        assert_no_exception(page)
        memory.append((name or "playback", *_memory_mb(pid)))
    page.close()
    return memory


def main() -> None:
    from playwright.sync_api import sync_playwright

    from tests.browser.conftest import CHROMIUM_FLAGS, free_port, start_streamlit, stop

    parser = argparse.ArgumentParser()
    parser.add_argument("--rows", type=int, default=4_000_000)
    parser.add_argument(
        "--concurrent", type=int, default=18, help="sample copies at once: 18 gives about 130 agents a frame, 4M rows in 22 minutes"
    )
    parser.add_argument("--data", type=Path, help="an existing folder of 01_*.csv (location 101) instead of writing one")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        data = args.data or Path(scratch) / "data"
        if args.data is None:
            command = [sys.executable, "-m", "benchmarks.bench_scale", "--write", str(args.rows), str(data), str(args.concurrent)]
            subprocess.run(command, check=True)
        from intent_core.workspace import SAMPLE_DATA_DIR

        for name in ("01_background.png", "location_101.roadmap.json"):
            if not (data / name).exists():
                shutil.copy(SAMPLE_DATA_DIR / name, data / name)
        import pandas as pd

        started = time.perf_counter()
        rows = len(pd.read_csv(data / "01_tracks.csv"))
        pandas_s = time.perf_counter() - started
        workspace = Path(scratch) / "workspace"
        workspace.mkdir()
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_FLAGS)
            empty_s = sorted(_empty_page_seconds(browser, Path(scratch)))
            process, url = start_streamlit(workspace, ["--data", str(data)])
            try:
                cold_s = _open_playback(browser, url)
                memory_s = _open_playback(browser, url)
                memory = _visit_pages(browser, url, process.pid)
            finally:
                stop(process)
            returning, port = browser.new_context(viewport=VIEWPORT), free_port()
            process, url = start_streamlit(workspace, ["--data", str(data)], port=port)
            try:
                cached_s = _open_playback(browser, url)
                _open_playback(browser, url, returning)  # the browser's first visit to this address
            finally:
                stop(process)
            process, url = start_streamlit(workspace, ["--data", str(data)], port=port)
            try:
                returning_s = _open_playback(browser, url, returning)
            finally:
                stop(process)
            returning.close()
            browser.close()
    size_mb = (data / "01_tracks.csv").stat().st_size / 1e6 if args.data else float("nan")
    print(f"{rows:,} rows{f', tracks.csv {size_mb:.0f} MB' if args.data else ''}; baseline pandas.read_csv of the tracks: {pandas_s:.2f} s")
    median_empty_s = empty_s[len(empty_s) // 2]
    print(
        f"  Streamlit's empty page (a one-line app on its own server), to its line: median {median_empty_s:.2f} s "
        f"({empty_s[0]:.2f}-{empty_s[-1]:.2f} s, {len(empty_s)} new tabs): the baseline"
    )
    print("  Playback, to the first map (of which Streamlit's own page shell, the baseline):")
    small = rows < 1_000_000
    for name, (shell_s, total_s, arrows_s), goal in (
        ("cold: new server, empty workspace", cold_s, f"goal <= {3 if small else 6} s"),
        ("new server, the workspace's cache", cached_s, f"goal <= {1.5 if small else 3} s"),
        ("second tab, same server (in memory)", memory_s, ""),
        ("new server, cache, returning browser", returning_s, ""),
    ):
        print(
            f"    {name:38s} {total_s:6.2f} s  (shell {shell_s:5.2f} s, the app {total_s - shell_s:5.2f} s; arrows at {arrows_s:5.2f} s; "
            f"{total_s / median_empty_s:4.2f}x the empty page)  {goal}"
        )
    print("  server memory after each page (resident / peak):")
    for name, rss_mb, peak_mb in memory:
        print(f"    {name:12s} {rss_mb:6.0f} MB / {peak_mb:6.0f} MB")
    print(f"  (goal at 4M rows: at most 1200 MB; {'met' if max(p for _, _, p in memory) <= 1200 else 'MISSED'} by the peak)")


if __name__ == "__main__":
    main()
