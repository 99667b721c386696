"""The paper's experiments 1 and 2 (and the split comparison), run on the same data and seeds.

Each variant changes the base model in one setting. Runs go to ``RESULTS_DIR/runs/<variant>_s<seed>``
(a full model folder with metrics and curves); ``results.csv`` has one row per run and
``results.md`` the tables in the paper's layout with the paper's numbers beside ours.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Final

import pandas as pd

from intent_core.experiments import check_split
from intent_core.fileio import require_empty_folder
from intent_core.metrics import baselines_of
from intent_core.paper_results import PAPER_EXPERIMENT_1, PAPER_EXPERIMENT_2
from intent_core.presets import PRESETS
from intent_core.training import TrainConfig
from intent_core.windows import WindowConfig


def best_preset_overrides() -> dict[str, Any]:
    """The ``best`` preset as overrides of the paper's settings (every field where they differ)."""
    paper, best = PRESETS["paper"], PRESETS["best"]
    overrides: dict[str, Any] = {}
    for mine, theirs in ((best.window.to_dict(), paper.window.to_dict()), (best.training.to_dict(), paper.training.to_dict())):
        overrides.update({key: value for key, value in mine.items() if theirs.get(key) != value and key not in ("window_s", "stride_s")})
    overrides.update({key: value for key, value in best.architecture.items() if paper.architecture.get(key) != value})
    return overrides


@dataclass(frozen=True)
class Variant:
    name: str
    experiment: str
    title: str
    overrides: dict[str, Any]


VARIANTS: Final[tuple[Variant, ...]] = (
    Variant("features_5", "1", "5-feature model", {"feature_set": "5"}),
    Variant("features_7", "1", "7-feature model", {"feature_set": "7"}),
    Variant("features_11", "1", "11-feature model", {"feature_set": "11"}),
    Variant("features_13", "1", "13-feature model", {"feature_set": "13"}),
    Variant("base", "2", "base model", {}),
    Variant("regularisation", "2", "regularisation", {"dropout": 0.1, "l2": 1e-4}),
    Variant("bidirectional", "2", "bidirectional", {"bidirectional_first": True}),
    Variant("sigmoid", "2", "sigmoid", {"activation": "sigmoid"}),
    Variant("tanh", "2", "tanh", {"activation": "tanh"}),
    Variant("window_25", "2", "25 window", {"window_frames": 25}),
    Variant("layers_2", "2", "2 hidden layers", {"layers": 2}),
    Variant("layers_4", "2", "4 hidden layers", {"layers": 4}),
    Variant("lr_0.01", "2", "0.01 learning rate", {"learning_rate": 0.01}),
    Variant("horizon_1.5", "2", "1.5s prediction window", {"horizon_s": 1.5}),
    Variant("random_window_split", "split", "paper's random window split", {"split": "random-window"}),
    Variant("best", "ours", "best preset", best_preset_overrides()),
)
VARIANT_NAMES: Final[tuple[str, ...]] = tuple(v.name for v in VARIANTS)
BASE_ARCHITECTURE: Final[dict[str, Any]] = {"layers": 3, "units": 128, "activation": "relu"}
# features_11 is the base model (paper: "the 11 feature model as our base model"): run once.
SAME_AS: Final[dict[str, str]] = {"features_11": "base"}
PAPER_TABLE_ROWS: Final[tuple[tuple[str, str, str], ...]] = (
    ("Test Accuracy", "test_accuracy", "accuracy"),
    ("Test Precision", "test_precision", "precision"),
    ("Test Recall", "test_recall", "recall"),
    ("Test F1 Score", "test_macro_f1", "f1"),
    ("Test Loss", "test_loss", "loss"),
)
"""Rows of the paper's tables: label, our results column, the paper's metric key."""
RESULT_COLUMNS: Final[tuple[str, ...]] = (
    "variant",
    "experiment",
    "seed",
    "test_accuracy",
    "test_macro_f1",
    "test_precision",
    "test_recall",
    "test_loss",
    "val_accuracy",
    "val_macro_f1",
    "train_accuracy",
    "epochs",
    "test_windows",
    "seconds",
    "trees_accuracy",
    "trees_macro_f1",
    "kinematic_accuracy",
    "majority_accuracy",
)
BASELINE_TABLE_ROWS: Final[tuple[tuple[str, str], ...]] = (
    ("Trees baseline accuracy", "trees_accuracy"),
    ("Trees baseline macro-F1", "trees_macro_f1"),
    ("Kinematic baseline accuracy", "kinematic_accuracy"),
    ("Majority baseline accuracy", "majority_accuracy"),
)
"""Rows under each of our tables: the baselines on the very windows of each variant."""


_BASELINE_COLUMNS: Final[dict[str, tuple[str, str]]] = {
    "trees_accuracy": ("trees", "accuracy"),
    "trees_macro_f1": ("trees", "macro_f1"),
    "kinematic_accuracy": ("kinematic", "accuracy"),
    "majority_accuracy": ("majority", "accuracy"),
}


def select_variants(only: Sequence[str] | None) -> list[Variant]:
    if not only:
        return list(VARIANTS)
    unknown = [name for name in only if name not in VARIANT_NAMES]
    if unknown:
        raise ValueError(f"Unknown variant(s) {', '.join(unknown)} (known: {', '.join(VARIANT_NAMES)}).")
    return [variant for variant in VARIANTS if variant.name in only]


def _run_one(job: dict[str, Any]) -> dict[str, Any]:
    """One variant and seed; runs in a worker process."""
    import torch

    from intent_core.experiments import DataSpec, train_and_evaluate, with_overrides

    torch.set_num_threads(job["threads"])
    spec = DataSpec(Path(job["data_dir"]), [Path(p) for p in job["roadmaps"]], [Path(p) for p in job["labels_csvs"]], job["workspace"])
    training = TrainConfig(epochs=job["epochs"], seed=job["seed"], patience=job["patience"])
    window, architecture, training = with_overrides(WindowConfig(), dict(BASE_ARCHITECTURE), training, job["overrides"])
    # The sweep's folder was checked once; a run folder left by an earlier, forced sweep is replaced.
    result = train_and_evaluate(
        spec, job["train_ids"], job["test_ids"], window, architecture, training, out_dir=Path(job["out_dir"]), force=True
    )
    metrics = result.metrics
    baselines = baselines_of(metrics)
    return {
        "variant": job["variant"],
        "experiment": job["experiment"],
        "seed": job["seed"],
        "test_accuracy": metrics["test"]["accuracy"],
        "test_macro_f1": metrics["test"]["macro_f1"],
        "test_precision": metrics["test"]["precision"],
        "test_recall": metrics["test"]["recall"],
        "test_loss": metrics["test"]["loss"],
        "val_accuracy": metrics["val"]["accuracy"],
        "val_macro_f1": metrics["val"]["macro_f1"],
        "train_accuracy": metrics["train"]["accuracy"],
        "epochs": metrics["epochs_run"],
        "test_windows": metrics["test"]["n"],
        "seconds": round(result.seconds, 1),
        **{column: baselines[name][key] for column, (name, key) in _BASELINE_COLUMNS.items()},
    }


def run_ablation(
    data_dir: Path,
    train_ids: Sequence[int],
    test_ids: Sequence[int],
    out_dir: Path,
    *,
    roadmaps: Sequence[Path] = (),
    labels_csvs: Sequence[Path] = (),
    workspace: Path | None = None,
    epochs: int = 50,
    seeds: int = 1,
    only: Sequence[str] | None = None,
    jobs: int | None = None,
    patience: int | None = None,
    on_done: Callable[[dict[str, Any], int, int], None] | None = None,
    force: bool = False,
) -> pd.DataFrame:
    """Run the chosen variants x seeds (in parallel processes) and write the results files into
    ``out_dir``, which must be empty unless ``force``."""
    variants = select_variants(only)
    out_dir = Path(out_dir)
    check_split(train_ids, test_ids)
    require_empty_folder(out_dir, force, "ablation results")
    (out_dir / "runs").mkdir(parents=True, exist_ok=True)
    cores = os.cpu_count() or 1
    jobs = max(1, min(jobs or cores, cores))
    threads = max(1, cores // jobs)
    planned = [v for v in variants if SAME_AS.get(v.name) not in {w.name for w in variants}]
    job_list = [
        {
            "variant": variant.name,
            "experiment": variant.experiment,
            "overrides": variant.overrides,
            "seed": seed,
            "data_dir": str(data_dir),
            "roadmaps": [str(p) for p in roadmaps],
            "labels_csvs": [str(p) for p in labels_csvs],
            "workspace": str(workspace) if workspace else None,
            "train_ids": list(train_ids),
            "test_ids": list(test_ids),
            "epochs": epochs,
            "patience": patience,
            "threads": threads,
            "out_dir": str(out_dir / "runs" / f"{variant.name}_s{seed}"),
        }
        for variant in planned
        for seed in range(seeds)
    ]
    rows: list[dict[str, Any]] = []
    started = time.perf_counter()
    if jobs == 1:
        for job in job_list:
            rows.append(_run_one(job))
            if on_done:
                on_done(rows[-1], len(rows), len(job_list))
    else:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
            futures = [pool.submit(_run_one, job) for job in job_list]
            for future in as_completed(futures):
                rows.append(future.result())
                if on_done:
                    on_done(rows[-1], len(rows), len(job_list))
    # Variants identical to another one share its runs.
    chosen = {v.name for v in variants}
    for alias, target in SAME_AS.items():
        if alias in chosen and target in chosen:
            experiment = next(v.experiment for v in VARIANTS if v.name == alias)
            rows += [{**row, "variant": alias, "experiment": experiment} for row in rows if row["variant"] == target]
    order = {name: index for index, name in enumerate(VARIANT_NAMES)}
    results = pd.DataFrame(rows, columns=list(RESULT_COLUMNS))
    results = results.sort_values(["variant", "seed"], key=lambda s: s.map(order) if s.name == "variant" else s).reset_index(drop=True)
    results.to_csv(out_dir / "results.csv", index=False)
    (out_dir / "results.md").write_text(results_markdown(results, epochs=epochs, seeds=seeds))
    (out_dir / "ablation.json").write_text(
        json.dumps(
            {
                "train": list(train_ids),
                "test": list(test_ids),
                "epochs": epochs,
                "seeds": seeds,
                "seconds": round(time.perf_counter() - started, 1),
            },
            indent=2,
        )
    )
    return results


def _cell(values: pd.Series) -> str:
    values = values.dropna()
    if values.empty:
        return "–"
    if len(values) == 1:
        return f"{values.iloc[0]:.4f}"
    return f"{values.mean():.4f} ± {values.std(ddof=1):.4f}"


def results_markdown(results: pd.DataFrame, *, epochs: int, seeds: int) -> str:
    """Tables 1 and 2 in the paper's layout (metrics as rows, variants as columns), ours first and
    the paper's published numbers below, plus the split comparison."""
    metric_rows = PAPER_TABLE_ROWS
    lines = [f"# Ablation ({epochs} epochs, {seeds} seed{'s' if seeds > 1 else ''}; mean ± std over seeds)", ""]
    for experiment, caption, paper in (
        ("1", "Experiment 1: feature sets", PAPER_EXPERIMENT_1),
        ("2", "Experiment 2: model variants", PAPER_EXPERIMENT_2),
    ):
        names = [v.name for v in VARIANTS if v.experiment == experiment and v.name in set(results["variant"])]
        if not names:
            continue
        titles = {v.name: v.title for v in VARIANTS}
        lines += [f"## {caption}", "", "| Metric | " + " | ".join(titles[n] for n in names) + " |", "|---" * (len(names) + 1) + "|"]
        for label, ours, _ in metric_rows:
            lines.append(f"| {label} | " + " | ".join(_cell(results.loc[results["variant"] == n, ours]) for n in names) + " |")
        for label, column in BASELINE_TABLE_ROWS:
            if column in results and results[column].notna().any():
                lines.append(f"| {label} | " + " | ".join(_cell(results.loc[results["variant"] == n, column]) for n in names) + " |")
        lines += [
            "",
            "Published in the paper (real inD, random window split):",
            "",
            "| Metric | " + " | ".join(titles[n] for n in names) + " |",
            "|---" * (len(names) + 1) + "|",
        ]
        for label, _, key in metric_rows:
            lines.append(f"| {label} | " + " | ".join(f"{paper[n][key]:.4f}" if n in paper else "–" for n in names) + " |")
        lines.append("")
    if {"base", "random_window_split"} <= set(results["variant"]):
        lines += [
            "## Validation split: by track (ours) against random windows (the paper's)",
            "",
            "| split | val accuracy | test accuracy | gap |",
            "|---|---|---|---|",
        ]
        for name, label in (("base", "by track"), ("random_window_split", "random windows")):
            rows = results[results["variant"] == name]
            gap = (rows["val_accuracy"] - rows["test_accuracy"]).mean()
            lines.append(f"| {label} | {_cell(rows['val_accuracy'])} | {_cell(rows['test_accuracy'])} | {gap:+.4f} |")
        lines += ["", "A random window split puts overlapping windows of one track on both sides, so validation flatters the model.", ""]
    if {"base", "best"} <= set(results["variant"]):
        lines += [
            "## The paper's setup against this project's best preset (same windows for each model and its baselines)",
            "",
            "| model | test accuracy | test macro-F1 | trees baseline accuracy | kinematic baseline accuracy | epochs |",
            "|---|---|---|---|---|---|",
        ]
        for name, label in (("base", "paper preset"), ("best", "best preset")):
            rows = results[results["variant"] == name]
            cells = [_cell(rows[c]) for c in ("test_accuracy", "test_macro_f1", "trees_accuracy", "kinematic_accuracy", "epochs")]
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"
