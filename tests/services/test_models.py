"""The models service: the saved models a workspace lists and the ablation results it reads."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from intent_core.errors import IntentError
from intent_core.services.models import SAVED_MODEL_COLUMNS, read_ablation_results, saved_models_table
from intent_core.workspace import REPO_ROOT, Workspace


def test_the_shipped_model_and_a_workspace_model_without_records_are_listed(tmp_path: Path) -> None:
    workspace = Workspace(tmp_path / "ws")
    copied = workspace.models_dir / "copy"
    shutil.copytree(REPO_ROOT / "data" / "models" / "intent-base", copied)
    (copied / "metrics.json").unlink()
    (copied / "history.json").unlink(missing_ok=True)
    table = saved_models_table(workspace).set_index("model")
    assert tuple(table.reset_index().columns) == SAVED_MODEL_COLUMNS
    shipped = json.loads((REPO_ROOT / "data" / "models" / "intent-base" / "metrics.json").read_text())
    assert table.loc["intent-base", "where"] == "shipped" and table.loc["intent-base", "test accuracy"] == shipped["test"]["accuracy"]
    assert (
        table.loc["copy", "where"] == "workspace" and pd.isna(table.loc["copy", "epochs"]) and pd.isna(table.loc["copy", "test accuracy"])
    )


def test_ablation_results_of_either_kind_and_a_folder_that_is_none(tmp_path: Path) -> None:
    with pytest.raises(IntentError, match=r"results\.csv does not exist \(expected a folder written by `python -m intent_core ablate`\)"):
        read_ablation_results(tmp_path / "nothing")
    variants = tmp_path / "variants"
    variants.mkdir()
    pd.DataFrame({"variant": ["base", "best"], "seed": [0, 0], "accuracy": [0.7, 0.8], "error": ["", "out of memory"]}).to_csv(
        variants / "results.csv", index=False
    )
    read = read_ablation_results(variants)
    assert read.split == "recordings" and list(read.finished["variant"]) == ["base"] and list(read.failed["variant"]) == ["best"]
    (variants / "results.csv").write_text("seed,accuracy\n0,0.5\n")
    with pytest.raises(IntentError, match="has no variant column"):
        read_ablation_results(variants)
    locations = tmp_path / "locations"
    locations.mkdir()
    pd.DataFrame({"held_out": [101, 102], "preset": ["transfer"] * 2, "seed": [0, 0], "error": [None, "boom"]}).to_csv(
        locations / "locations.csv", index=False
    )
    read = read_ablation_results(locations)
    assert read.split == "location" and list(read.finished["held_out"]) == [101] and list(read.failed["held_out"]) == [102]
