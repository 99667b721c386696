"""The paper's experiments 1 and 2 (and the split comparison), run on the same data and seeds.

Each variant changes the base model in one setting. Runs go to ``RESULTS_DIR/runs/<variant>_s<seed>``
(a full model folder with metrics and curves); ``results.csv`` has one row per run and
``results.md`` the tables in the paper's layout with the paper's numbers beside ours.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Final

import pandas as pd

from intent_core.experiments.paper_tables import results_markdown
from intent_core.experiments.runs import DataSpec, check_split, train_and_evaluate
from intent_core.experiments.specs import AblationJobSpec
from intent_core.experiments.variants import SAME_AS, VARIANT_NAMES, VARIANTS, Variant, select_variants
from intent_core.fileio import require_empty_folder
from intent_core.model.metrics import baselines_of
from intent_core.model.presets import PRESETS
from intent_core.threads import configure_torch, usable_cores

RUNS_DIR: Final[str] = "runs"
RESULTS_CSV: Final[str] = "results.csv"
RESULTS_MD: Final[str] = "results.md"
ABLATION_JSON: Final[str] = "ablation.json"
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
_BASELINE_COLUMNS: Final[dict[str, tuple[str, str]]] = {
    "trees_accuracy": ("trees", "accuracy"),
    "trees_macro_f1": ("trees", "macro_f1"),
    "kinematic_accuracy": ("kinematic", "accuracy"),
    "majority_accuracy": ("majority", "accuracy"),
}


@dataclass(frozen=True)
class _Run:
    """One variant and seed, as a worker process receives it."""

    spec: AblationJobSpec
    variant: Variant
    seed: int
    threads: int
    out_dir: str


def _run_one(run: _Run) -> dict[str, Any]:
    """One variant and seed; runs in a worker process."""

    configure_torch(threads=run.threads)
    spec = run.spec
    data = DataSpec(
        Path(spec.data_dir), [Path(p) for p in spec.roadmaps], [Path(p) for p in spec.labels_csvs], spec.workspace, spec.dataset
    )
    # The sweep's epochs, seed and patience first: a variant's own settings (best's patience) win.
    base = PRESETS["paper"].settings.with_values({"epochs": spec.epochs, "seed": run.seed, "patience": spec.patience})
    settings = run.variant.settings(base)
    # The sweep's folder was checked once; a run folder left by an earlier, forced sweep is replaced.
    result = train_and_evaluate(data, spec.train_ids, spec.test_ids, settings, out_dir=Path(run.out_dir), force=True)
    metrics = result.metrics
    baselines = baselines_of(metrics)
    return {
        "variant": run.variant.name,
        "experiment": run.variant.experiment,
        "seed": run.seed,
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
    spec: AblationJobSpec,
    *,
    on_done: Callable[[dict[str, Any], int, int], None] | None = None,
    force: bool = False,
) -> pd.DataFrame:
    """Run the chosen variants x seeds (in parallel processes) and write the results files into
    ``spec.out_dir``, which must be empty unless ``force``."""
    variants = select_variants(spec.only)
    out_dir = Path(spec.out_dir)
    check_split(spec.train_ids, spec.test_ids)
    require_empty_folder(out_dir, force, "ablation results")
    (out_dir / RUNS_DIR).mkdir(parents=True, exist_ok=True)
    cores = usable_cores()
    jobs = max(1, min(spec.jobs or cores, cores))
    threads = max(1, cores // jobs)
    planned = [v for v in variants if SAME_AS.get(v.name) not in {w.name for w in variants}]
    runs = [
        _Run(spec, variant, seed, threads, str(out_dir / RUNS_DIR / f"{variant.name}_s{seed}"))
        for variant in planned
        for seed in range(spec.seeds)
    ]
    rows: list[dict[str, Any]] = []
    started = time.perf_counter()
    if jobs == 1:
        for run in runs:
            rows.append(_run_one(run))
            if on_done:
                on_done(rows[-1], len(rows), len(runs))
    else:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
            futures = [pool.submit(_run_one, run) for run in runs]
            for future in as_completed(futures):
                rows.append(future.result())
                if on_done:
                    on_done(rows[-1], len(rows), len(runs))
    # Variants identical to another one share its runs.
    chosen = {v.name for v in variants}
    for alias, target in SAME_AS.items():
        if alias in chosen and target in chosen:
            experiment = next(v.experiment for v in VARIANTS if v.name == alias)
            rows += [{**row, "variant": alias, "experiment": experiment} for row in rows if row["variant"] == target]
    order = {name: index for index, name in enumerate(VARIANT_NAMES)}
    results = pd.DataFrame(rows, columns=list(RESULT_COLUMNS))
    results = results.sort_values(["variant", "seed"], key=lambda s: s.map(order) if s.name == "variant" else s).reset_index(drop=True)
    results.to_csv(out_dir / RESULTS_CSV, index=False)
    (out_dir / RESULTS_MD).write_text(results_markdown(results, epochs=spec.epochs, seeds=spec.seeds))
    summary = {"train": list(spec.train_ids), "test": list(spec.test_ids), "epochs": spec.epochs, "seeds": spec.seeds}
    (out_dir / ABLATION_JSON).write_text(json.dumps({**summary, "seconds": round(time.perf_counter() - started, 1)}, indent=2))
    return results
