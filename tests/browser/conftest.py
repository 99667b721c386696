"""Real-browser fixtures: a Streamlit server on a free loopback port, and headless Chromium.

Chromium is Debian's (/usr/bin/chromium), driven by Playwright; `.ci/run` installs it. Without it
these tests skip, unless INTENT_REQUIRE_BROWSER=1 (as in CI), where they fail.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from intent_core.workspace import REPO_ROOT

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
ARTIFACTS_DIR = REPO_ROOT / "artifacts" / "screenshots"
SERVER_START_TIMEOUT_S = 90


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def start_streamlit(
    workspace: Path, extra_args: list[str] | None = None, port: int | None = None, script: Path | None = None
) -> tuple[subprocess.Popen, str]:
    """A new app server on ``workspace`` (on ``port``, or a free one): the process and its URL.
    ``script`` serves another Streamlit script than the app (a benchmark's empty page)."""
    port = port or free_port()
    env = {**os.environ, "INTENT_WORKSPACE": str(workspace)}
    command = [
        sys.executable,
        "-m",
        "streamlit",
        "run",
        str(script or REPO_ROOT / "app.py"),
        "--server.port",
        str(port),
        "--server.address",
        "127.0.0.1",
        "--server.headless",
        "true",
        "--browser.gatherUsageStats",
        "false",
        "--server.fileWatcherType",
        "none",
    ]
    if extra_args:
        command += ["--", *extra_args]
    log = open(workspace / "streamlit.log", "w")  # noqa: SIM115 - closed with the process
    process = subprocess.Popen(command, cwd=REPO_ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + SERVER_START_TIMEOUT_S
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"streamlit exited early: {(workspace / 'streamlit.log').read_text()[-2000:]}")
        try:
            with urllib.request.urlopen(f"{url}/_stcore/health", timeout=2) as response:
                if response.status == 200:
                    return process, url
        except OSError:
            time.sleep(0.3)
    process.kill()
    raise RuntimeError("streamlit did not answer on its health endpoint in time")


@contextmanager
def private_app(workspace: Path) -> Iterator[str]:
    """A server of its own (own workspace), for tests that must see a fresh process or write files."""
    process, url = start_streamlit(workspace)
    try:
        yield url
    finally:
        stop(process)


def stop(process: subprocess.Popen) -> None:
    process.terminate()
    try:
        process.wait(timeout=10)
    except subprocess.TimeoutExpired:
        process.kill()


@pytest.fixture(scope="session")
def chromium_path() -> Path:
    if not CHROMIUM.exists():
        if os.environ.get("INTENT_REQUIRE_BROWSER") == "1":
            pytest.fail(f"{CHROMIUM} is missing: install Debian's chromium and chromium-driver")
        pytest.skip(f"{CHROMIUM} is not installed")
    return CHROMIUM


@pytest.fixture(scope="session")
def app_url(tmp_path_factory: pytest.TempPathFactory, chromium_path: Path) -> Iterator[str]:
    process, url = start_streamlit(tmp_path_factory.mktemp("browser_workspace"))
    yield url
    stop(process)


@pytest.fixture(scope="session")
def browser(chromium_path: Path):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        instance = playwright.chromium.launch(executable_path=str(chromium_path), args=CHROMIUM_FLAGS)
        yield instance
        instance.close()


@pytest.fixture()
def page(browser):
    context = browser.new_context(viewport={"width": 1500, "height": 1900})
    page = context.new_page()
    yield page
    context.close()


def screenshot(page, name: str) -> Path:
    ARTIFACTS_DIR.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS_DIR / f"{name}.png"
    page.screenshot(path=str(path), full_page=True)
    return path


SCRIPT_RUNS_JS = "() => Math.max(0, ...Array.from(document.querySelectorAll('[data-intent-runs]'), (e) => Number(e.dataset.intentRuns)))"


def script_runs(page) -> int:
    """How many whole-script runs of this tab's session the page shows as finished (0 before the first)."""
    return int(page.evaluate(SCRIPT_RUNS_JS))


def wait_for_app(page, since: int | None = None, timeout_ms: int = 60_000) -> int:
    """Wait until a script run has finished after ``since`` (the value of :func:`script_runs`
    taken before the action that reruns the app), or the first run when ``since`` is None, and
    the app shows nothing running; return the runs now finished. Taking ``since`` first is what
    keeps this from returning before the rerun began."""
    page.wait_for_selector('[data-testid="stApp"]', timeout=timeout_ms)
    page.wait_for_function(f"(since) => ({SCRIPT_RUNS_JS})() > since", arg=since or 0, timeout=timeout_ms)
    page.wait_for_function(
        "() => !document.querySelector('[data-testid=\"stStatusWidget\"]')"
        " || !document.querySelector('[data-testid=\"stStatusWidget\"]').innerText.includes('Running')",
        timeout=timeout_ms,
    )
    return script_runs(page)


SETTLED_BOXES_JS = """async ([selectors, still_ms, timeout_ms]) => {
    await document.fonts.ready;
    const measure = () => JSON.stringify(selectors.map((s) => {
        const r = document.querySelector(s)?.getBoundingClientRect();
        return r ? {x: r.x, y: r.y, width: r.width, height: r.height} : null;
    }));
    const started = performance.now();
    let last = measure(), since = performance.now();
    while (performance.now() - since < still_ms) {
        await new Promise((done) => requestAnimationFrame(() => done()));
        const now = measure();
        if (now !== last) { last = now; since = performance.now(); }
        if (performance.now() - started > timeout_ms) { return null; }
    }
    return JSON.parse(last);
}"""


def settled_boxes(page, selectors: list[str], still_ms: int = 500, timeout_ms: int = 30_000) -> list[dict | None]:
    """The page boxes of ``selectors``, measured together once the fonts are in and the layout
    has held still for ``still_ms`` (a box measured while a late element pushes the page down
    would be compared with one measured after it)."""
    boxes = page.evaluate(SETTLED_BOXES_JS, [selectors, still_ms, timeout_ms])
    assert boxes is not None, f"the layout of {selectors} never held still for {still_ms} ms in {timeout_ms} ms"
    return boxes


def assert_no_exception(page) -> None:
    assert page.locator('[data-testid="stException"]').count() == 0, page.locator('[data-testid="stException"]').first.inner_text()


def by_key(page, key: str, inner: str = ""):
    """The visible widget with Streamlit key ``key`` (its container carries the class
    ``st-key-<key>``; a rerun can leave a hidden stale copy beside it), or the ``inner`` element
    inside it, e.g. "input" or "button"."""
    locator = page.locator(f".st-key-{key}:visible")
    return locator.locator(f"{inner}:visible") if inner else locator
