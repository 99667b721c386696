"""The workspace knows its folders; models and ablations are listed from them."""

from __future__ import annotations

import os
from datetime import datetime
from pathlib import Path

from intent_core.roadmap import Roadmap, find_roadmap_path, roadmap_filename, workspace_roadmap_path
from intent_core.workspace import SHIPPED_MODELS_DIR, Workspace, is_shipped_model


def test_folders_and_resolution(tmp_path: Path, monkeypatch) -> None:
    space = Workspace(tmp_path)
    assert (space.cache_dir, space.store_path, space.jobs_dir) == (tmp_path / "cache", tmp_path / "labels.sqlite", tmp_path / "jobs")
    assert space.new_ablation_dir(datetime(2026, 12, 15, 9, 30, 5)) == tmp_path / "ablations" / "20261215-093005"
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "env"))
    assert Workspace.resolve().root == tmp_path / "env" and Workspace.resolve(tmp_path).root == tmp_path


def test_model_dirs_list_shipped_first_then_newest_trained(tmp_path: Path) -> None:
    space = Workspace(tmp_path)
    for name, mtime in (("old", 1_000), ("new", 2_000)):
        (space.models_dir / name).mkdir(parents=True)
        (space.models_dir / name / "config.json").write_text("{}")
        os.utime(space.models_dir / name / "config.json", (mtime, mtime))
        os.utime(space.models_dir / name, (mtime, mtime))
    found = space.model_dirs()
    shipped = sorted(p.parent.name for p in SHIPPED_MODELS_DIR.glob("*/config.json"))
    assert [p.name for p in found] == [*shipped, "new", "old"]
    assert all(is_shipped_model(p) for p in found[: len(shipped)]) and not is_shipped_model(found[-1])


def test_a_workspace_roadmap_wins_and_save_keeps_a_backup(small_dataset_dir: Path, tmp_path: Path) -> None:
    space = Workspace(tmp_path)
    assert find_roadmap_path(101, small_dataset_dir, space) == small_dataset_dir / roadmap_filename(101)
    roadmap = Roadmap.load(small_dataset_dir / roadmap_filename(101))
    target = workspace_roadmap_path(101, space)
    assert roadmap.save_with_backup(target) is None  # nothing to back up the first time
    first = target.read_text()
    backup = roadmap.save_with_backup(target)
    assert backup == target.with_name(target.name + ".bak") and backup.read_text() == first
    assert find_roadmap_path(101, small_dataset_dir, space) == target
