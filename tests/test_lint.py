"""The code base stays lint-clean (ruff, configured in pyproject.toml)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from intent_core.workspace import REPO_ROOT

# Linting is not behaviour a mutant can change, and it takes seconds.
pytestmark = pytest.mark.slow


def coverage_free_env() -> dict[str, str]:
    """This process's environment without what makes a Python subprocess start coverage
    (pyproject's ``patch = ["subprocess"]``): for tools that run none of the project's code."""
    return {name: value for name, value in os.environ.items() if not name.startswith("COVERAGE_PROCESS_")}


def test_ruff_check_passes() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "."], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120, env=coverage_free_env()
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_passes_on_the_core() -> None:
    """Types are checked on intent_core (settings in pyproject.toml; the restructured packages
    are held to the strict flags)."""
    # Without coverage's subprocess hook: mypy runs none of the project's code, and tracing it cost
    # 8 s of its 25.
    result = subprocess.run(
        [sys.executable, "-m", "mypy"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=600, env=coverage_free_env()
    )
    assert result.returncode == 0, result.stdout + result.stderr
