"""The ablation sweep in-process, workers in parallel: progress, shared runs and its files."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pandas as pd
import pytest

from intent_core.experiments.ablation import RESULT_COLUMNS, run_ablation
from intent_core.experiments.specs import AblationJobSpec
from intent_core.experiments.variants import VARIANTS


@pytest.mark.slow
def test_a_parallel_sweep_reports_progress_shares_the_base_run_and_writes_its_files(
    small_dataset_dir: Path, tmp_path: Path, clean_main: None
) -> None:
    out = tmp_path / "sweep"
    spec = AblationJobSpec(
        data_dir=str(small_dataset_dir), train_ids=(7,), test_ids=(8,), workspace=str(tmp_path / "ws"), out_dir=str(out),
        epochs=1, seeds=2, only=("tanh", "features_11", "base"), jobs=2,
    )  # fmt: skip
    progress: list[tuple[str, int, int]] = []
    started = time.perf_counter()
    results = run_ablation(spec, on_done=lambda row, done, total: progress.append((row["variant"], done, total)))
    elapsed = time.perf_counter() - started

    # Four runs (base and tanh, two seeds each; features_11 is the base model, run once).
    assert [(done, total) for _, done, total in progress] == [(1, 4), (2, 4), (3, 4), (4, 4)]
    assert sorted(variant for variant, _, _ in progress) == ["base", "base", "tanh", "tanh"]
    assert sorted(p.name for p in (out / "runs").iterdir()) == ["base_s0", "base_s1", "tanh_s0", "tanh_s1"]

    written = pd.read_csv(out / "results.csv", keep_default_na=False)
    assert list(written.columns) == list(RESULT_COLUMNS), "no index column"
    assert written["error"].tolist() == [""] * 6, "no run failed"
    # The CSV reads the experiment ("1", "2", "ours") back as numbers where it can.
    pd.testing.assert_frame_equal(written.drop(columns="experiment"), results.drop(columns="experiment"), check_dtype=False)
    assert written["experiment"].astype(str).tolist() == results["experiment"].astype(str).tolist()
    order = [v.name for v in VARIANTS]
    assert written[["variant", "seed"]].values.tolist() == sorted(
        [[name, seed] for name in ("base", "features_11", "tanh") for seed in (0, 1)], key=lambda pair: (order.index(pair[0]), pair[1])
    )
    base, alias = written[written["variant"] == "base"], written[written["variant"] == "features_11"]
    assert base["test_accuracy"].tolist() == alias["test_accuracy"].tolist()
    assert set(alias["experiment"].astype(str)) == {next(v.experiment for v in VARIANTS if v.name == "features_11")}
    for row in written.itertuples():
        if row.variant != "features_11":
            metrics = json.loads((out / "runs" / f"{row.variant}_s{row.seed}" / "metrics.json").read_text())
            assert row.test_accuracy == metrics["test"]["accuracy"]

    summary = json.loads((out / "ablation.json").read_text())
    assert {key: summary[key] for key in ("train", "test", "epochs", "seeds")} == {"train": [7], "test": [8], "epochs": 1, "seeds": 2}
    assert 0 < summary["seconds"] <= elapsed + 0.1
