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


def test_the_playback_and_roads_pages_load_a_recording_before_torch_is_needed() -> None:
    """The app's first page loads and labels the recording while torch is imported beside it
    (``warm_torch_in_background``): nothing those steps import may pull torch in first."""
    modules = _modules_after(
        "import ui.context, ui.player, ui.figures, ui.road_figures, ui.navigation, ui.playback_state\n"
        "from ui.context import load_recording_cached, labels_cached, scene_cached\n"
    )
    assert "torch" not in modules


@pytest.mark.slow
def test_torch_warms_up_on_a_thread_of_its_own_once() -> None:
    code = (
        "import sys, threading\n"
        "from intent_core import threads\n"
        "threads.warm_torch_in_background(); first = threads._warm_up\n"
        "threads.warm_torch_in_background(); assert threads._warm_up is first\n"
        "first.join(timeout=120)\n"
        "import torch\n"
        "assert torch.get_num_threads() == threads.APP_TORCH_THREADS, torch.get_num_threads()\n"
    )
    assert "torch" in _modules_after(code)
