"""How many threads torch may use, and the priority of background work: one policy, one place.

Two torch threads on two cores collapse when anything else runs (training fell from 1079 to 127
windows/s beside one busy process): a thread that loses its core stalls the other at every
synchronisation. So torch gets as many intra-op threads as this process may use cores, and a
background job started by the app runs at a lower priority and leaves one core to the app.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from typing import Final

BACKGROUND_NICENESS: Final[int] = 10
"""How much nicer (lower priority) a background training or ablation worker runs."""
APP_TORCH_THREADS: Final[int] = 1
"""Intra-op threads in the app's own process. Its model work is small batches (a stretch of frames,
one track's timeline) beside the browser that draws them, so the machine is never idle. On 2 cores
(``python -m benchmarks.bench_app_threads``) a second thread gains a quarter when nothing else runs
and costs 2.2-3.2x beside one busy process. Training and evaluation run in processes of their own
under :func:`torch_threads`."""


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's count)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def torch_threads(*, leave_one_core: bool = False, cores: int | None = None) -> int:
    """The intra-op thread count the policy gives: every usable core, one fewer (at least one)
    for a background job that shares the machine with the app."""
    available = usable_cores() if cores is None else max(1, cores)
    return max(1, available - 1) if leave_one_core else available


def configure_torch(*, leave_one_core: bool = False, threads: int | None = None) -> int:
    """Set torch's intra-op threads by the policy (or to ``threads``); returns the count set."""
    import torch

    count = threads if threads is not None else torch_threads(leave_one_core=leave_one_core)
    torch.set_num_threads(max(1, count))
    return torch.get_num_threads()


def run_in_background() -> None:
    """Lower this process's priority (a background job): the app and the browser come first."""
    with contextlib.suppress(OSError):  # not permitted here: the job still runs, at normal priority
        os.nice(BACKGROUND_NICENESS)


_warm_up: threading.Thread | None = None


def warm_torch_in_background() -> None:
    """Import torch and set the app's threads (APP_TORCH_THREADS) on a thread of its own, once per
    process. The app calls it when a page has been sent, so the next page that needs a model finds
    torch (two seconds of imports) in; run beside the first page, the imports held the interpreter
    and made the first map later. A page that needs a model imports torch itself and simply waits
    for the import to finish."""
    global _warm_up
    if _warm_up is None and "torch" not in sys.modules:
        _warm_up = threading.Thread(target=configure_torch, kwargs={"threads": APP_TORCH_THREADS}, name="torch-warm-up", daemon=True)
        _warm_up.start()
