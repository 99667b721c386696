"""The server's start (app.py's lifespan): connections without Nagle's delay, the pages' modules imported
before the first page, the first recording read beside it."""

from __future__ import annotations

import asyncio.base_events
import logging
import threading

import ui.startup
from intent_core.workspace import REPO_ROOT
from ui.serving import _set_nodelay_any_tcp
from ui.startup import WARM_MODULES, lifespan, warm_imports


def test_streamlit_run_app_py_serves_the_studio_as_an_app_with_its_start() -> None:
    from streamlit.web.server.app_discovery import discover_asgi_app

    found = discover_asgi_app(REPO_ROOT / "app.py")
    assert found.is_asgi_app and found.import_string == "app:app"
    assert (REPO_ROOT / "studio.py").is_file()


def test_every_warm_module_imports_and_one_that_cannot_is_named_not_raised(caplog) -> None:
    assert warm_imports() == []
    assert {"pandas", "numpy", "intent_core.playback", "ui.player"} <= set(WARM_MODULES)
    with caplog.at_level(logging.WARNING):
        assert warm_imports(("no_such_module_here",)) == ["no_such_module_here"]


def test_the_lifespan_imports_then_serves_while_the_first_recording_is_read(monkeypatch) -> None:
    monkeypatch.setattr(asyncio.base_events, "_set_nodelay", asyncio.base_events._set_nodelay)  # restored after the test
    read_on: list[str] = []
    read = threading.Event()
    monkeypatch.setattr(ui.startup, "_warm_first_recording", lambda: (read_on.append(threading.current_thread().name), read.set()))

    async def start_and_stop() -> bool:
        async with lifespan(None):
            import sys

            # Connections accepted from here on send without Nagle's delay (ui.serving).
            return all(name in sys.modules for name in WARM_MODULES) and asyncio.base_events._set_nodelay is _set_nodelay_any_tcp

    # On a thread of its own: a browser test earlier in this worker may hold a running event loop here.
    outcome: list[bool] = []
    runner = threading.Thread(target=lambda: outcome.append(asyncio.run(start_and_stop())))
    runner.start()
    runner.join(timeout=60)
    assert outcome == [True]
    # On a thread of its own (ui.context.warm_first_recording): the server answers meanwhile.
    assert read.wait(timeout=30) and read_on == ["first-recording"]


def test_the_start_imports_no_torch() -> None:
    """torch warms after the first page: two seconds of its imports would hold the server's start."""
    import subprocess
    import sys

    code = "import sys\nfrom ui.startup import warm_imports\nassert warm_imports() == []\nprint('torch' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120, check=True)
    assert result.stdout.strip() == "False"
