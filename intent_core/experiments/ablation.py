"""The paper's experiments 1 and 2 (and the split comparison), run on the same data and seeds.

Each variant changes the base model in one setting. Runs go to ``RESULTS_DIR/runs/<variant>_s<seed>``
(a full model folder with metrics and curves); ``results.csv`` has one row per run and
``results.md`` the tables in the paper's layout with the paper's numbers beside ours.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Final

import pandas as pd

from intent_core.engine import TaskOutcome, TaskResources, pack_files, ray_session, require_visible_folder, unpack_files
from intent_core.errors import IntentError
from intent_core.experiments.paper_tables import results_markdown
from intent_core.experiments.runs import DataSpec, check_split, train_and_evaluate
from intent_core.experiments.specs import AblationJobSpec
from intent_core.experiments.variants import SAME_AS, VARIANT_NAMES, VARIANTS, Variant, select_variants
from intent_core.fileio import atomic_write_text, require_empty_folder
from intent_core.model.metrics import baselines_of
from intent_core.model.presets import PRESETS
from intent_core.threads import configure_torch, usable_cores

RUNS_DIR: Final[str] = "runs"
PROGRESS_DIR: Final[str] = ".progress"
"""Under ``runs/`` while a local sweep runs: ``total`` (the number of runs) and, per run under way,
``<run>.json`` with its epochs so far, so that the job can show progress before a run ends."""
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
    "error",
)
"""``error`` is empty for a finished run and the reason for a failed one (its metrics are then empty)."""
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
    data = data_of(spec)
    # The sweep's epochs, seed and patience first: a variant's own settings (best's patience) win.
    base = PRESETS["paper"].settings.with_values({"epochs": spec.epochs, "seed": run.seed, "patience": spec.patience})
    settings = run.variant.settings(base)
    progress = Path(run.out_dir).parent / PROGRESS_DIR / f"{Path(run.out_dir).name}.json"

    def on_epoch(record: Any, total: int) -> bool:
        with contextlib.suppress(OSError):  # progress is a courtesy: a run never fails on it
            atomic_write_text(progress, json.dumps({"epoch": record.epoch, "epochs": total}))
        return True

    # The sweep's folder was checked once; a run folder left by an earlier, forced sweep is replaced.
    try:
        result = train_and_evaluate(data, spec.train_ids, spec.test_ids, settings, out_dir=Path(run.out_dir), force=True, on_epoch=on_epoch)
    finally:
        progress.unlink(missing_ok=True)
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


@dataclass(frozen=True)
class ShippedData:
    """A sweep's inputs as bytes, for nodes that do not see the driver's folders (``--ship-data``):
    each keyed by its path relative to the recordings folder, or by its file name."""

    recordings: dict[str, bytes]
    roadmaps: dict[str, bytes]
    labels_csvs: dict[str, bytes]
    origins: dict[str, str]
    """Each shipped roadmap's and labels CSV's name and its path on the driver (for the provenance)."""


def ship_data(spec: AblationJobSpec) -> ShippedData:
    """Read the split's recordings, their locations' roadmaps and the labels CSVs (on the driver)."""
    from intent_core.data import find_recording

    data = data_of(spec)
    data_dir = Path(spec.data_dir)
    recordings: dict[str, bytes] = {}
    locations = set()
    for recording_id in (*spec.train_ids, *spec.test_ids):
        recordings |= pack_files(find_recording(data_dir, recording_id, spec.dataset).files.values(), data_dir)
        locations.add(data.meta_of(recording_id).location_id)
    roadmaps, origins = {}, {}
    for location in sorted(locations):
        try:
            path = data.roadmap_path_for(location)
        except IntentError:
            continue  # labelled from a labels CSV only
        roadmaps[f"{location}_{path.name}"] = path.read_bytes()
        origins[f"{location}_{path.name}"] = str(path.resolve())
    labels = {f"{index}_{Path(p).name}": Path(p).read_bytes() for index, p in enumerate(spec.labels_csvs)}
    origins |= {f"{index}_{Path(p).name}": str(Path(p).resolve()) for index, p in enumerate(spec.labels_csvs)}
    return ShippedData(recordings, roadmaps, labels, origins)


def data_of(spec: AblationJobSpec) -> DataSpec:
    """The recordings and labels a sweep's spec names."""
    return DataSpec(
        Path(spec.data_dir), [Path(p) for p in spec.roadmaps], [Path(p) for p in spec.labels_csvs], spec.workspace, spec.dataset,
        spec.label_source,
    )  # fmt: skip


def _run_on_node(run: _Run, shipped: ShippedData | None) -> tuple[dict[str, Any], dict[str, bytes]]:
    """One variant and seed as a Ray task: trained in a scratch folder on whichever node runs it,
    and sent back whole (the row and the run folder's files), so nothing needs a shared disk but
    the recordings, and not even those with ``shipped``."""
    with tempfile.TemporaryDirectory(prefix="intent-run-") as scratch_dir:
        scratch = Path(scratch_dir)
        spec = run.spec
        if shipped is not None:
            unpack_files(shipped.recordings, scratch / "data")
            spec = replace(
                spec,
                data_dir=str(scratch / "data"),
                roadmaps=tuple(map(str, unpack_files(shipped.roadmaps, scratch / "roadmaps"))),
                labels_csvs=tuple(map(str, unpack_files(shipped.labels_csvs, scratch / "labels"))),
                workspace=str(scratch / "workspace"),
            )
        else:
            require_visible_folder(spec.data_dir)
        row = _run_one(replace(run, spec=spec, out_dir=str(scratch / "run")))
        files = pack_files(sorted((scratch / "run").rglob("*")), scratch / "run")
    return row, files


def _receive_run(files: dict[str, bytes], run: _Run, shipped: ShippedData | None) -> None:
    """Write a run folder sent back by a node; a shipped run's config names the driver's files."""
    folder = Path(run.out_dir)
    if folder.exists():
        import shutil

        shutil.rmtree(folder)
    unpack_files(files, folder)
    config_path = folder / "config.json"
    if shipped is not None and config_path.is_file():
        config = json.loads(config_path.read_text(encoding="utf-8"))
        data = config.setdefault("data", {})
        data["data_dir"] = str(Path(run.spec.data_dir).resolve())
        data["shipped_to_nodes"] = True
        for entry in [*data.get("roadmaps", {}).values(), *(data.get("label_source") or [])]:
            if isinstance(entry, dict) and "path" in entry:
                entry["path"] = shipped.origins.get(Path(entry["path"]).name, entry["path"])
        config_path.write_text(json.dumps(config, indent=2), encoding="utf-8")


def _failed_row(run: _Run, error: str) -> dict[str, Any]:
    return {"variant": run.variant.name, "experiment": run.variant.experiment, "seed": run.seed, "error": error}


def _results_table(rows: list[dict[str, Any]], variants: list[Variant]) -> pd.DataFrame:
    """The runs as the results table: aliases share their target's runs, variants in the paper's order."""
    chosen = {v.name for v in variants}
    rows = list(rows)
    for alias, target in SAME_AS.items():
        if alias in chosen and target in chosen:
            experiment = next(v.experiment for v in VARIANTS if v.name == alias)
            rows += [{**row, "variant": alias, "experiment": experiment} for row in rows if row["variant"] == target]
    order = {name: index for index, name in enumerate(VARIANT_NAMES)}
    results = pd.DataFrame(rows, columns=list(RESULT_COLUMNS))
    results["error"] = results["error"].astype(object).fillna("")
    return results.sort_values(["variant", "seed"], key=lambda s: s.map(order) if s.name == "variant" else s).reset_index(drop=True)


def _write_results(
    out_dir: Path, spec: AblationJobSpec, rows: list[dict[str, Any]], variants: list[Variant], planned_runs: int, started: float,
    *, interrupted: bool = False,
) -> pd.DataFrame:  # fmt: skip
    """Write results.csv, results.md and ablation.json for the runs so far (rewritten as runs
    finish, so a stopped sweep leaves a readable partial table)."""
    from intent_core.fileio import atomic_write_text

    results = _results_table(rows, variants)
    finished = [row for row in rows if not row.get("error")]
    atomic_write_text(out_dir / RESULTS_CSV, results.to_csv(index=False))
    atomic_write_text(out_dir / RESULTS_MD, results_markdown(results[results["error"] == ""], epochs=spec.epochs, seeds=spec.seeds))
    summary = {
        "train": list(spec.train_ids), "test": list(spec.test_ids), "epochs": spec.epochs, "seeds": spec.seeds,
        "engine": spec.engine_config.name, "runs_planned": planned_runs, "runs_finished": len(finished),
        "runs_failed": len(rows) - len(finished), "complete": len(rows) == planned_runs and not interrupted,
    }  # fmt: skip
    atomic_write_text(out_dir / ABLATION_JSON, json.dumps({**summary, "seconds": round(time.perf_counter() - started, 1)}, indent=2))
    return results


def run_ablation(
    spec: AblationJobSpec,
    *,
    on_done: Callable[[dict[str, Any], int, int], None] | None = None,
    force: bool = False,
) -> pd.DataFrame:
    """Run the chosen variants x seeds (in parallel processes, or as Ray tasks with ``spec``'s
    engine) and write the results files into ``spec.out_dir``, which must be empty unless
    ``force``. The table is rewritten as each run finishes; on Ray a failed run (after its retry)
    is a row with its ``error`` and the sweep goes on."""
    variants = select_variants(spec.only)
    out_dir = Path(spec.out_dir)
    check_split(spec.train_ids, spec.test_ids)
    engine = spec.engine_config
    require_empty_folder(out_dir, force, "ablation results")
    (out_dir / RUNS_DIR).mkdir(parents=True, exist_ok=True)
    cores = usable_cores()
    jobs = max(1, min(spec.jobs or cores, cores))
    # On Ray each run is a one-CPU task and the cluster's scheduler decides how many run at once.
    threads = 1 if engine.is_ray else max(1, cores // jobs)
    planned = [v for v in variants if SAME_AS.get(v.name) not in {w.name for w in variants}]
    runs = [
        _Run(spec, variant, seed, threads, str(out_dir / RUNS_DIR / f"{variant.name}_s{seed}"))
        for variant in planned
        for seed in range(spec.seeds)
    ]
    rows: list[dict[str, Any]] = []
    started = time.perf_counter()
    progress_dir = out_dir / RUNS_DIR / PROGRESS_DIR
    progress_dir.mkdir(exist_ok=True)
    atomic_write_text(progress_dir / "total", str(len(runs)))

    def finished(row: dict[str, Any]) -> None:
        rows.append(row)
        _write_results(out_dir, spec, rows, variants, len(runs), started)
        if on_done:
            on_done(row, len(rows), len(runs))

    try:
        if engine.is_ray:
            _run_on_ray(spec, runs, finished)
        elif jobs == 1:
            for run in runs:
                finished(_run_one(run))
        else:
            with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
                futures = [pool.submit(_run_one, run) for run in runs]
                for future in as_completed(futures):
                    finished(future.result())
    except KeyboardInterrupt:
        _write_results(out_dir, spec, rows, variants, len(runs), started, interrupted=True)
        raise
    finally:
        shutil.rmtree(progress_dir, ignore_errors=True)
    return _write_results(out_dir, spec, rows, variants, len(runs), started)


def sweep_progress(out_dir: Path | str, finished: int) -> float | None:
    """The share of a local sweep done, counting the epochs of the runs under way: ``finished``
    runs plus each running one's epochs so far over its epochs, over the runs planned. None when
    the sweep left no note of its plan (not started, on Ray, or done)."""
    progress_dir = Path(out_dir) / RUNS_DIR / PROGRESS_DIR
    try:
        total = int((progress_dir / "total").read_text(encoding="ascii"))
    except (OSError, ValueError):
        return None
    running = 0.0
    for path in progress_dir.glob("*.json"):
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
            running += min(1.0, max(0.0, record["epoch"] / record["epochs"]))
        except (OSError, ValueError, KeyError, TypeError, ZeroDivisionError):
            continue  # being written, or gone this instant
    return min(1.0, (finished + running) / total) if total > 0 else None


def _run_on_ray(spec: AblationJobSpec, runs: list[_Run], finished: Callable[[dict[str, Any]], None]) -> None:
    from intent_core.engine import RayRun

    engine = spec.engine_config
    shipped = ship_data(spec) if engine.ship_data else None

    def received(outcome: TaskOutcome[_Run, tuple[dict[str, Any], dict[str, bytes]]], _progress: object) -> None:
        if outcome.result is None:
            finished(_failed_row(outcome.item, outcome.error or "failed"))
            return
        row, files = outcome.result
        _receive_run(files, outcome.item, shipped)
        finished(row)

    resources = TaskResources(num_cpus=1.0, num_gpus=spec.gpus_per_run)
    with ray_session(engine.address) as ray:
        RayRun(_run_on_node, runs, resources, shipped).run(ray, received)


def failed_runs(results: pd.DataFrame) -> pd.DataFrame:
    """The rows of runs that failed (their ``error`` is set)."""
    errors = results["error"] if "error" in results else pd.Series("", index=results.index)
    return results[errors.fillna("").astype(str) != ""]
