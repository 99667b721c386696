"""Leave-one-location-out (#28): the plan, a real tiny sweep through the CLI, the summary's numbers
computed apart from the code, and the trees on the network's own inputs beside the usual ones."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from intent_core.cli import main
from intent_core.errors import IntentError
from intent_core.experiments.locations import (
    LOCATION_COLUMNS,
    MODELS,
    display_table,
    location_groups,
    locations_markdown,
    plan_runs,
    read_location_results,
    summary_table,
)
from intent_core.experiments.runs import DataSpec
from intent_core.model.fitted_baselines import TREES_ON_INPUTS


def test_each_location_is_held_out_in_turn_with_every_other_location_for_training(small_dataset_dir: Path, tmp_path: Path) -> None:
    data = DataSpec(small_dataset_dir, workspace=tmp_path)
    assert location_groups(data, [8, 7]) == {101: [7], 102: [8]}
    runs = plan_runs(data, [7, 8], ["best", "transfer"], seeds=2)
    assert [(r.held_out, r.preset, r.seed, r.train_ids, r.test_ids) for r in runs] == [
        (101, "best", 0, (8,), (7,)), (101, "best", 1, (8,), (7,)), (101, "transfer", 0, (8,), (7,)), (101, "transfer", 1, (8,), (7,)),
        (102, "best", 0, (7,), (8,)), (102, "best", 1, (7,), (8,)), (102, "transfer", 0, (7,), (8,)), (102, "transfer", 1, (7,), (8,)),
    ]  # fmt: skip
    with pytest.raises(IntentError, match="two locations or more; found location 101 \\(1 recordings\\)"):
        location_groups(data, [7])
    with pytest.raises(ValueError, match="Unknown preset 'fast'"):
        plan_runs(data, [7, 8], ["fast"], seeds=1)


def _row(held_out: int, preset: str, seed: int, lstm: float, trees: float, error: str = "") -> dict:
    row = {column: np.nan for column in LOCATION_COLUMNS}
    row |= {"held_out": held_out, "preset": preset, "seed": seed, "error": error}
    for model in MODELS:
        for score in ("accuracy", "near_accuracy", "macro_f1"):
            row[f"{model}_{score}"] = lstm if model == "lstm" else trees
    return row


def test_the_summary_is_the_mean_and_population_sd_over_seeds_and_leaves_failed_runs_out() -> None:
    results = pd.DataFrame(
        [_row(101, "transfer", 0, 0.8, 0.5), _row(101, "transfer", 1, 0.6, 0.7), _row(101, "transfer", 2, 0.0, 0.0, error="boom")]
    )
    table = summary_table(results).iloc[0]
    assert table["runs"] == 2
    assert table["lstm_accuracy_mean"] == pytest.approx(0.7)
    assert table["lstm_accuracy_sd"] == pytest.approx(0.1)  # |0.8 - 0.7| = |0.6 - 0.7|
    assert table["trees_near_accuracy_mean"] == pytest.approx(0.6)
    shown = display_table(results, "accuracy")
    assert shown.iloc[0]["model"] == "0.700 ± 0.100"
    assert shown.iloc[0]["trees (inD columns)"] == "0.600 ± 0.100"
    assert "| 101 | transfer | 2 | 0.700 ± 0.100 |" in locations_markdown(results)


@pytest.mark.slow
def test_a_tiny_sweep_through_the_cli_writes_a_row_per_run_with_the_baselines_on_the_same_windows(
    small_dataset_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "lolo"
    argv = ["ablate", "--split", "location", "--presets", "transfer", "--data", str(small_dataset_dir), "--train", "7", "--test", "8"]
    argv += ["--out", str(out), "--epochs", "1", "--seeds", "1", "--jobs", "1", "--workspace", str(tmp_path / "ws"), "--labels", "auto"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "location 101 held out, transfer seed 0: accuracy" in printed
    results = read_location_results(out)
    assert results is not None
    assert list(results["held_out"]) == [101, 102]
    assert (results["error"] == "").all()
    assert (results["epochs"] == 1).all()
    assert (results["networks"] == 1).all()
    for column in ("lstm_accuracy", "trees_accuracy", f"{TREES_ON_INPUTS}_accuracy", "kinematic_accuracy", "majority_accuracy"):
        assert results[column].between(0.0, 1.0).all(), column
    assert json.loads((out / "locations.json").read_text())["complete"] is True
    assert "## Accuracy within 3 s of the event" in (out / "locations.md").read_text()

    # As shipped, each run is the preset's own ensemble (transfer: 3 networks).
    assert main([*argv, "--force", "--as-shipped"]) == 0
    shipped = read_location_results(out)
    assert shipped is not None and (shipped["networks"] == 3).all() and (shipped["error"] == "").all()

    assert main([*argv, "--force", "--engine", "ray"]) == 1
    assert "--split location compares presets (--presets), on this machine" in capsys.readouterr().err


def test_a_folder_without_a_locations_table_or_with_a_foreign_one_reads_as_none(tmp_path: Path) -> None:
    assert read_location_results(tmp_path) is None
    (tmp_path / "locations.csv").write_text("a,b\n1,2\n")
    assert read_location_results(tmp_path) is None


def test_a_sweeps_overrides_replace_the_presets_settings_in_every_run(small_dataset_dir: Path, tmp_path: Path, monkeypatch) -> None:
    import intent_core.experiments.locations as locations

    class Captured(Exception):
        pass

    seen: list = []

    def capture(data, train_ids, test_ids, settings, **kwargs):
        seen.append(settings)
        raise Captured

    monkeypatch.setattr(locations, "train_and_evaluate", capture)
    data = DataSpec(small_dataset_dir, workspace=tmp_path)
    for overrides in ({"measurement_noise": 0.0}, None):
        for run in plan_runs(data, [7, 8], ["transfer"], seeds=1, overrides=overrides):
            with pytest.raises(Captured):
                locations.run_one(run)
    assert [settings.training.measurement_noise for settings in seen] == [0.0, 0.0, 1.0, 1.0]  # then the preset's own
    assert {settings.training.ensemble for settings in seen} == {1}
