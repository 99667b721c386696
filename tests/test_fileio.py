"""Atomic writes: a staged folder replaces its target whole, or not at all."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from intent_core.errors import IntentError
from intent_core.fileio import require_empty_folder, staged_folder


def test_a_crash_inside_a_staged_folder_leaves_the_target_as_it_was(tmp_path: Path) -> None:
    target = tmp_path / "model"
    target.mkdir()
    (target / "weights").write_text("old")
    with pytest.raises(RuntimeError), staged_folder(target) as staging:
        (staging / "weights").write_text("half")
        raise RuntimeError("killed mid-write")
    assert (target / "weights").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["model"], "the staging folder is removed"
    with staged_folder(target) as staging:
        (staging / "weights").write_text("new")
        (staging / "weights").chmod(0o600)  # as safetensors leaves its file
    assert [p.name for p in target.iterdir()] == ["weights"] and (target / "weights").read_text() == "new"
    umask = os.umask(0)
    os.umask(umask)
    assert (target / "weights").stat().st_mode & 0o777 == 0o666 & ~umask, "a model folder is readable like any written file"
    assert target.stat().st_mode & 0o777 == 0o777 & ~umask
    assert [p.name for p in tmp_path.iterdir()] == ["model"]


def test_require_empty_folder(tmp_path: Path) -> None:
    require_empty_folder(tmp_path / "new", force=False, what="model")
    (tmp_path / "empty").mkdir()
    require_empty_folder(tmp_path / "empty", force=False, what="model")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(IntentError, match="full is not empty: choose a new folder for the model, or pass --force"):
        require_empty_folder(tmp_path / "full", force=False, what="model")
    require_empty_folder(tmp_path / "full", force=True, what="model")
    with pytest.raises(IntentError, match="is a file, not a folder"):
        require_empty_folder(tmp_path / "full" / "x", force=True, what="model")
