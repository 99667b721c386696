"""How pyarrow hands the memory it freed back to the system: one policy, one place.

Every process: mimalloc, pyarrow's default allocator, keeps freed pages for a while by default, so
the CSV reader's blocks and a table converted to pandas stayed resident beside the DataFrame.
Purging at once (:func:`purge_freed_pages_at_once`, called when ``intent_core`` is imported)
lowers the peak of loading 4M rows from 854 to 704 MB at no measurable cost in time
(benchmarks/bench_scale).

One-shot `evaluate` (:func:`return_freed_memory`): it reads the recordings, labels them, and only
then loads and runs the model. Even purging at once, mimalloc keeps the pages its CSV reader's
worker threads freed, so on a fresh clone, with nothing parsed yet, the model's work came on top
of them: 414-430 MB at the peak, against 389-396 MB once the workspace had its parse cache (#31).
pyarrow's jemalloc, told to purge freed pages at once, hands them back (``python -m
benchmarks.bench_evaluate``). Measured too:

- other allocators do not: the system allocator (glibc) kept more at 2M rows (624 against 420 MB
  peak);
- the cost is speed: a 2M-row CSV parses in 1.2 s against 0.85 s. So jemalloc is for `evaluate`,
  whose peak has a bar and whose recordings are a small part of its time, not for the app's
  long-lived server, which parses the big recordings people wait on.

pyarrow picks its allocator and reads its options once, from the environment, when it is
imported, so the policy is environment variables set before that (a user's own settings stand).
"""

from __future__ import annotations

import os
import sys
from typing import Final

MIMALLOC_PURGE_ENV_VAR: Final[str] = "MIMALLOC_PURGE_DELAY"
"""Milliseconds mimalloc waits before it hands freed pages back."""
ARROW_POOL_ENV_VAR: Final[str] = "ARROW_DEFAULT_MEMORY_POOL"
"""pyarrow's allocator, read once when pyarrow is imported."""
ARROW_JEMALLOC_CONF_ENV_VAR: Final[str] = "JE_ARROW_MALLOC_CONF"
"""The options of pyarrow's own jemalloc (its symbols carry the ``je_arrow_`` prefix)."""
PURGE_AT_ONCE: Final[str] = "dirty_decay_ms:0,muzzy_decay_ms:0"
"""Freed pages go back to the system when they are freed, not seconds later."""


def purge_freed_pages_at_once() -> None:
    """Make mimalloc hand freed pages back at once (see the module docstring); only takes effect
    before pyarrow is first imported."""
    os.environ.setdefault(MIMALLOC_PURGE_ENV_VAR, "0")


def return_freed_memory() -> bool:
    """Make pyarrow's allocator hand freed pages back at once (see the module docstring), for
    this process and the processes it starts. Returns whether it could: pyarrow must not be
    imported yet, and pyarrow's jemalloc is built into its Linux wheels only."""
    if "pyarrow" in sys.modules or not sys.platform.startswith("linux"):
        return False
    os.environ.setdefault(ARROW_POOL_ENV_VAR, "jemalloc")
    os.environ.setdefault(ARROW_JEMALLOC_CONF_ENV_VAR, PURGE_AT_ONCE)
    return True
