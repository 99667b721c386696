"""Start-up: commands that need no model never import torch (a second and 150 MiB saved)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from intent_core.workspace import REPO_ROOT, SAMPLE_DATA_DIR


def _modules_after(code: str) -> set[str]:
    """The modules a fresh interpreter holds after running ``code``."""
    script = f"{code}\nimport sys\nprint('\\n'.join(sorted(sys.modules)))"
    result = subprocess.run([sys.executable, "-c", script], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120, check=True)
    return set(result.stdout.split())


@pytest.mark.parametrize(
    "argv",
    [
        ["--help"],
        ["label", "--help"],
        ["train", "--help"],
        ["validate", str(SAMPLE_DATA_DIR)],
        ["label", "--data", str(SAMPLE_DATA_DIR), "--recording", "1"],
    ],
)
def test_commands_without_a_model_do_not_import_torch(argv: list[str]) -> None:
    code = (
        "import contextlib, io\n"
        "from intent_core.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
        "    try:\n"
        f"        main({argv!r})\n"
        "    except SystemExit:\n"
        "        pass\n"
    )
    modules = _modules_after(code)
    assert "torch" not in modules, f"{' '.join(argv)} imported torch"
    assert "intent_core.sample.traffic" not in modules, f"{' '.join(argv)} imported the sample generator"


def test_pyarrow_returns_freed_memory_at_once_unless_the_user_chose_otherwise() -> None:
    """intent_core sets mimalloc's purge delay to 0 before pyarrow loads (a lower peak when
    loading big recordings), and leaves a value the user set alone."""
    import os

    code = "import intent_core, os, pyarrow; print(os.environ['MIMALLOC_PURGE_DELAY'])"
    environment = {key: value for key, value in os.environ.items() if key != "MIMALLOC_PURGE_DELAY"}
    ours = subprocess.run([sys.executable, "-c", code], cwd=REPO_ROOT, env=environment, capture_output=True, text=True, check=True)
    theirs = subprocess.run(
        [sys.executable, "-c", code],
        cwd=REPO_ROOT,
        env={**environment, "MIMALLOC_PURGE_DELAY": "25"},
        capture_output=True,
        text=True,
        check=True,
    )
    assert (ours.stdout.strip(), theirs.stdout.strip()) == ("0", "25")
