"""What the server does once, before it answers its first page (``app.py``'s lifespan).

A new server's first page used to import about 540 modules inside its script run (pandas alone
is 294 of them): 1.4-1.6 s of a 3.2-3.4 s first map on the sample, on 2 cores, against 0.1-0.2 s
for the next tab. Imported here, before the server answers, the first run takes 0.5-0.8 s (#31).
torch is not among them: it warms after the first page (:func:`intent_core.threads.warm_torch_in_background`),
since two seconds of its imports would hold the server's start.
"""

from __future__ import annotations

import importlib
import inspect
import sys
import threading
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any, Final

from streamlit.logger import get_logger

from ui.serving import send_without_delay

_LOGGER: Final = get_logger(__name__)

WARM_MODULES: Final[tuple[str, ...]] = (
    "numpy",
    "pandas",
    "pyarrow",
    "pyarrow.csv",
    "shapely",
    "PIL.Image",
    "PIL.PngImagePlugin",
    "intent_core.data",
    "intent_core.labelling",
    "intent_core.playback",
    "intent_core.store",
    "intent_core.rounds",
    "intent_core.services.labels",
    "intent_core.services.models",
    "ui.context",
    "ui.player",
    "ui.figures",
    "ui.review",
    "ui.review_rounds",
    "ui.roads",
    "ui.road_figures",
    "ui.model_views",
    "ui.settings_form",
)
"""The modules the pages' first runs imported, heaviest first."""


def warm_imports(names: tuple[str, ...] = WARM_MODULES) -> list[str]:
    """Import ``names``; those that cannot be imported (the page that needs one says why when it
    runs), the server starts all the same."""
    failed = []
    for name in names:
        try:
            importlib.import_module(name)
        except ImportError as error:
            _LOGGER.warning("%s could not be imported at the server's start: %s", name, error)
            failed.append(name)
    return failed


def warm_module_files() -> None:
    """Map every imported module to its file, as Python's ``inspect`` does once per module.

    The first element a Streamlit process draws asks whether it runs in a REPL
    (``streamlit.env_util.is_repl``: ``inspect.stack()``), and ``inspect`` then resolves the real
    path of every module imported so far: 60-100 ms of a new server's first page, on 2 cores.
    Done here, after the imports, the first page finds the map made."""
    inspect.stack()


@asynccontextmanager
async def lifespan(_app: Any) -> AsyncIterator[None]:
    """The server's start: its connections set to send at once, the pages' modules imported, then
    serve, while the first recording is read on a thread of its own
    (:func:`ui.context.warm_first_recording`)."""
    if not send_without_delay():
        _LOGGER.warning("asyncio has no TCP_NODELAY hook here: each answer on a kept-alive connection may wait 40 ms")
    started = time.perf_counter()
    warm_imports()
    warm_module_files()
    _LOGGER.info("imported the pages' modules in %.2f s", time.perf_counter() - started)
    threading.Thread(target=_warm_first_recording, name="first-recording", daemon=True).start()
    yield


def _warm_first_recording() -> None:
    from ui.context import warm_first_recording

    started = time.perf_counter()
    problem = warm_first_recording(sys.argv[1:])
    if problem is None:
        _LOGGER.info("read the first recording in %.2f s", time.perf_counter() - started)
    else:
        _LOGGER.info("did not read the first recording ahead (the page will say why): %s", problem)
