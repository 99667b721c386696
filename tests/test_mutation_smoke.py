"""A fixed list of mutants, each of which its test must kill (the CI part of docs/mutation.md).

Each mutant is a one-line change a real bug could make. It is applied to a scratch copy of the
code, and the test that guards it runs there and must fail. A change to the code that makes a
snippet disappear fails here too, so the list is kept in step with the code.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from intent_core.workspace import REPO_ROOT

# Not under mutmut itself (it would copy mutated code), and each case runs pytest again: slow.
pytestmark = pytest.mark.slow


@dataclass(frozen=True)
class FixedMutant:
    """One mutant: ``original`` (once in ``path``) becomes ``mutated``; ``test`` must then fail."""

    name: str
    path: str
    original: str
    mutated: str
    test: str


FIXED_MUTANTS = (
    FixedMutant(
        "the recording cache is never read",
        "intent_core/data/cache.py",
        "    cached = _read(paths, expected)",
        "    cached = None",
        "tests/data/test_ind.py::test_cache_is_used_and_invalidated_when_source_changes",
    ),
    FixedMutant(
        "early stopping keeps the last epoch's weights",
        "intent_core/model/training.py",
        "        model.load_state_dict(best_state)",
        "        pass",
        "tests/model/test_training.py::test_early_stopping_restores_the_best_epoch",
    ),
    FixedMutant(
        "the kinematic baseline's lateral term has the wrong sign",
        "intent_core/model/metrics.py",
        "return np.asarray(change, dtype=float) + LATERAL_GAIN_DEG_PER_MPS * lateral",
        "return np.asarray(change, dtype=float) - LATERAL_GAIN_DEG_PER_MPS * lateral",
        "tests/model/test_metrics.py::test_kinematic_baseline_reads_lateral_motion_left_positive",
    ),
    FixedMutant(
        "the lasso keeps the smaller loop",
        "ui/roads.py",
        "shape = max(parts, key=lambda g: g.area)",
        "shape = min(parts, key=lambda g: g.area)",
        "tests/ui/test_roads.py::test_lasso_paths_become_valid_simple_polygons",
    ),
    FixedMutant(
        "a one-maneuver training split breaks the trees baseline",
        "intent_core/model/metrics.py",
        "        if len(present) == 1:",
        "        if False:",
        "tests/model/test_metrics.py::test_trees_baseline_learns_what_a_window_summary_shows",
    ),
)

_COPIED = ("intent_core", "ui", "tests", "pyproject.toml")


@pytest.fixture(scope="module")
def scratch_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("mutant_scratch")
    for name in _COPIED:
        source = REPO_ROOT / name
        if source.is_dir():
            shutil.copytree(source, root / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy(source, root / name)
    (root / "data").symlink_to(REPO_ROOT / "data")  # the bundled sample and model, read-only
    # Unmutated, every guarding test passes there: a failure below is the mutant's doing.
    clean = _pytest_in(root, sorted({mutant.test for mutant in FIXED_MUTANTS}))
    assert clean.returncode == 0, f"the guarding tests fail on the unmutated copy:\n{clean.stdout[-1500:]}"
    return root


def _pytest_in(root: Path, tests: list[str]) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "--no-cov", *tests]
    # Coverage of the scratch copy would be of no file the report counts: leave it out.
    env = {key: value for key, value in os.environ.items() if not key.startswith("COVERAGE_")}
    return subprocess.run(command, cwd=root, env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("mutant", FIXED_MUTANTS, ids=[m.name for m in FIXED_MUTANTS])
def test_the_guarding_test_kills_the_mutant(mutant: FixedMutant, scratch_root: Path) -> None:
    target = scratch_root / mutant.path
    pristine = target.read_text()
    assert pristine.count(mutant.original) == 1, f"{mutant.path} no longer holds {mutant.original!r} exactly once: update this list"
    target.write_text(pristine.replace(mutant.original, mutant.mutated))
    try:
        result = _pytest_in(scratch_root, [mutant.test])
    finally:
        target.write_text(pristine)
    # Exit status 1: tests ran and one failed (not 2, 4 or 5: an error, bad usage or no test).
    assert result.returncode == 1, f"{mutant.name}: {mutant.test} did not fail (exit {result.returncode})\n{result.stdout[-1500:]}"
