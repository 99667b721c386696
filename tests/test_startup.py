"""Start-up: commands that need no model never import torch (a second and 150 MiB saved)."""

from __future__ import annotations

import os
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


def test_the_pages_use_no_magic_so_the_server_turns_it_off() -> None:
    """The app's config turns Streamlit's "magic" off (its pass over each page's syntax tree cost
    a new server's first page 50-80 ms): no page may hold a bare expression that magic would have
    written (a value or a string that is not a docstring; calls are never written)."""
    import ast
    import tomllib

    config = tomllib.loads((REPO_ROOT / ".streamlit" / "config.toml").read_text())
    assert config["runner"]["magicEnabled"] is False
    written = []
    for path in [REPO_ROOT / "studio.py", REPO_ROOT / "app.py", *sorted((REPO_ROOT / "pages").glob("*.py"))]:
        for node in ast.walk(ast.parse(path.read_text())):
            for field in ("body", "orelse", "finalbody"):
                body = getattr(node, field, None)
                if not isinstance(body, list) or isinstance(node, ast.ClassDef):
                    continue  # a class body is never written by magic
                for index, statement in enumerate(body):
                    if not isinstance(statement, ast.Expr) or isinstance(statement.value, (ast.Call, ast.Await, ast.Yield)):
                        continue
                    docstring = index == 0 and isinstance(node, (ast.Module, ast.FunctionDef)) and field == "body"
                    if not (docstring and isinstance(statement.value, ast.Constant) and isinstance(statement.value.value, str)):
                        written.append(f"{path.name}:{statement.lineno}")
    assert written == []


def test_the_servers_start_maps_every_imported_module_to_its_file() -> None:
    """A new server's first element asks ``inspect`` for the stack, which resolves the file of
    every module imported so far once: the start does it, after its imports."""
    code = (
        "import inspect, os, sys\n"
        "from ui.startup import warm_imports, warm_module_files\n"
        "warm_imports(); warm_module_files()\n"
        "files = [m.__file__ for n, m in list(sys.modules.items()) if getattr(m, '__file__', None) and n.startswith(('pandas.', 'pyarrow.', 'intent_core.'))]\n"
        "mapped = [f for f in files if os.path.normcase(os.path.abspath(f)) in inspect.modulesbyfile]\n"
        "print(len(files), len(mapped))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120, check=True)
    files, mapped = (int(n) for n in result.stdout.split())
    assert files > 100 and mapped == files


@pytest.mark.slow
def test_playback_leaves_torch_and_the_model_until_its_map_is_drawn(tmp_path) -> None:
    """#31: Playback's first run (the browser's player has not drawn yet) starts neither torch's
    warm-up nor the model's load; once the player says its map is drawn, both come."""
    code = (
        "import sys\n"
        "from streamlit.testing.v1 import AppTest\n"
        "from intent_core import threads\n"
        f"app = AppTest.from_file({str(REPO_ROOT / 'studio.py')!r}, default_timeout=120)\n"
        "app.run()\n"
        "assert not app.exception, app.exception\n"
        "print(threads._warm_up is None, 'torch' in sys.modules, app.session_state['pb_held_model'])\n"
        "app.session_state['pb_map_shown'] = True\n"
        "app.run()\n"
        "from pathlib import Path\n"
        "from ui import context\n"
        "loading = context.model_load_begun(Path(app.session_state['pb_model']))\n"
        "print(threads._warm_up is not None or 'torch' in sys.modules, loading is not None, 'pb_held_model' in app.session_state)\n"
    )
    env = {**os.environ, "INTENT_WORKSPACE": str(tmp_path / "ws")}
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=300, check=True)
    held, shown = result.stdout.strip().splitlines()[-2:]
    assert held.split(" ", 2)[:2] == ["True", "False"] and held.endswith("intent-base"), held
    assert shown == "True True False", shown
