"""The thread policy: torch threads follow the usable cores, background jobs are nicer."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from intent_core.threads import BACKGROUND_NICENESS, torch_threads, usable_cores
from intent_core.workspace import REPO_ROOT


def test_threads_follow_the_cores_and_a_background_job_leaves_one() -> None:
    assert torch_threads(cores=4) == 4 and torch_threads(cores=4, leave_one_core=True) == 3
    assert torch_threads(cores=1, leave_one_core=True) == 1, "never zero"
    assert usable_cores() == len(os.sched_getaffinity(0))


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs CPU affinity")
def test_a_process_pinned_to_one_core_runs_torch_on_one_thread() -> None:
    code = (
        "import os; os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})\n"
        "from intent_core.threads import configure_torch, run_in_background\n"
        "print(configure_torch()); run_in_background(); print(os.nice(0))"
    )
    before = os.nice(0)
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO_ROOT, capture_output=True, text=True, check=True, timeout=120)
    threads, niceness = (int(line) for line in result.stdout.split())
    assert threads == 1
    assert niceness == min(before + BACKGROUND_NICENESS, 19)
