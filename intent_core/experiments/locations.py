"""Leave-one-location-out: train on every location but one, test on that one (#28).

A model that learnt a junction's coordinates scores well on new recordings of that junction and
poorly at another one; this split measures the second. Per held-out location, preset and seed one
model is trained on the recordings of the other locations and tested on the held-out location's,
with the baselines fitted on the very same training windows and scored on the same test windows.

Writes ``locations.csv`` (one row per run, rewritten as runs finish), ``locations.md`` (mean ± sd
per held-out location and preset, the baselines beside) and ``locations.json`` (the summary).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Final

import numpy as np
import pandas as pd

from intent_core.errors import IntentError
from intent_core.experiments.runs import DataSpec, train_and_evaluate
from intent_core.fileio import atomic_write_text, require_empty_folder
from intent_core.model.fitted_baselines import NETWORKS_ALONE, TREES_ON_INPUTS
from intent_core.model.metrics import NEAR_EVENT_S, accuracy_within, baselines_of
from intent_core.model.presets import PRESETS, get_preset
from intent_core.threads import configure_torch, usable_cores
from intent_core.workspace import LOCATION_RESULTS_FILE

LOCATIONS_CSV: Final[str] = LOCATION_RESULTS_FILE
LOCATIONS_MD: Final[str] = "locations.md"
LOCATIONS_JSON: Final[str] = "locations.json"
DEFAULT_PRESETS: Final[tuple[str, ...]] = ("best", "transfer")
MODELS: Final[tuple[str, ...]] = ("lstm", NETWORKS_ALONE, "trees", TREES_ON_INPUTS, "kinematic", "majority")
"""The scored models of a row: the preset's model, its networks without its trees (a preset with
``trees_weight``), then the baselines on its windows."""
MODEL_TITLES: Final[dict[str, str]] = {
    "lstm": "model",
    NETWORKS_ALONE: "its networks alone",
    "trees": "trees (inD columns)",
    TREES_ON_INPUTS: "trees (the network's inputs)",
    "kinematic": "kinematic rule",
    "majority": "majority",
}
LOCATION_COLUMNS: Final[tuple[str, ...]] = (
    "held_out", "preset", "seed", "train_recordings", "test_recordings", "test_windows", "networks", "epochs", "seconds",
    *(f"{model}_{score}" for model in MODELS for score in ("accuracy", "near_accuracy", "macro_f1")),
    "error",
)  # fmt: skip
"""``<model>_near_accuracy`` is the accuracy over the windows within NEAR_EVENT_S of the event."""


@dataclass(frozen=True)
class LocationRun:
    """One held-out location, preset and seed, as a worker process receives it."""

    data: DataSpec
    held_out: int
    train_ids: tuple[int, ...]
    test_ids: tuple[int, ...]
    preset: str
    seed: int
    epochs: int | None
    threads: int
    as_shipped: bool = False
    """Train the preset's own ensemble (3 networks for best and transfer) instead of one network."""
    overrides: tuple[tuple[str, Any], ...] = ()
    """Settings by name that replace the preset's in every run (e.g. ``(("measurement_noise", 0.0),)``)."""


def location_groups(data: DataSpec, recording_ids: Sequence[int]) -> dict[int, list[int]]:
    """The recordings by location, locations ascending; at least two locations, or one sentence."""
    groups: dict[int, list[int]] = {}
    for recording_id in sorted(set(map(int, recording_ids))):
        groups.setdefault(data.meta_of(recording_id).location_id, []).append(recording_id)
    if len(groups) < 2:
        found = ", ".join(f"{location} ({len(ids)} recordings)" for location, ids in groups.items()) or "none"
        raise IntentError(f"Leaving one location out needs recordings of two locations or more; found location {found}.")
    return dict(sorted(groups.items()))


def plan_runs(
    data: DataSpec,
    recording_ids: Sequence[int],
    presets: Sequence[str],
    seeds: int,
    epochs: int | None = None,
    threads: int = 1,
    as_shipped: bool = False,
    overrides: dict[str, Any] | None = None,
) -> list[LocationRun]:
    """Every held-out location x preset x seed (presets checked by name first)."""
    for name in presets:
        get_preset(name)
    groups = location_groups(data, recording_ids)
    return [
        LocationRun(
            data=data,
            held_out=location,
            train_ids=tuple(i for other, ids in groups.items() if other != location for i in ids),
            test_ids=tuple(test_ids),
            preset=preset,
            seed=seed,
            epochs=epochs,
            threads=threads,
            as_shipped=as_shipped,
            overrides=tuple(sorted((overrides or {}).items())),
        )
        for location, test_ids in groups.items()
        for preset in presets
        for seed in range(seeds)
    ]


def _scores(block: dict[str, Any] | None) -> tuple[float | None, float | None, float | None]:
    if not block:
        return None, None, None
    return block["accuracy"], accuracy_within(block["earliness"], NEAR_EVENT_S), block["macro_f1"]


def run_one(run: LocationRun) -> dict[str, Any]:
    """Train and test one run; its row of :data:`LOCATION_COLUMNS`."""
    configure_torch(threads=run.threads)
    settings = PRESETS[run.preset].settings
    # One network per seed by default: the seeds are the repeats whose spread the table reports.
    # As shipped, seed s trains the preset's members s*E .. s*E+E-1, so no two runs share a member.
    ensemble = settings.training.ensemble if run.as_shipped else 1
    values: dict[str, Any] = {**dict(run.overrides), "seed": run.seed * ensemble, "ensemble": ensemble}
    if run.epochs is not None:
        values["epochs"] = run.epochs
    result = train_and_evaluate(run.data, run.train_ids, run.test_ids, settings.with_values(values), preset=run.preset)
    metrics, baselines = result.metrics, baselines_of(result.metrics)
    row: dict[str, Any] = {
        "held_out": run.held_out, "preset": run.preset, "seed": run.seed,
        "train_recordings": ",".join(map(str, run.train_ids)), "test_recordings": ",".join(map(str, run.test_ids)),
        "test_windows": metrics["test"]["n"], "networks": metrics["ensemble"], "epochs": metrics["epochs_run"],
        "seconds": round(result.seconds, 1), "error": "",
    }  # fmt: skip
    for model in MODELS:
        block = metrics["test"] if model == "lstm" else baselines.get(model)
        row[f"{model}_accuracy"], row[f"{model}_near_accuracy"], row[f"{model}_macro_f1"] = _scores(block)
    return row


def summary_table(results: pd.DataFrame) -> pd.DataFrame:
    """Mean and sd (over seeds) of every score per held-out location and preset: columns
    ``<model>_<score>_mean`` and ``_sd``, one row per (held_out, preset), plus ``runs``."""
    finished = results[results["error"].fillna("") == ""]
    scores = [f"{model}_{score}" for model in MODELS for score in ("accuracy", "near_accuracy", "macro_f1")]
    grouped = finished.groupby(["held_out", "preset"], sort=True)[scores]
    table = grouped.mean().add_suffix("_mean").join(grouped.std(ddof=0).add_suffix("_sd"))
    table["runs"] = grouped.size()
    return table.reset_index()


def _cell(row: pd.Series, column: str) -> str:
    mean, sd = row.get(f"{column}_mean"), row.get(f"{column}_sd")
    if mean is None or pd.isna(mean):
        return "–"
    return f"{mean:.3f} ± {sd:.3f}"


SCORE_TITLES: Final[dict[str, str]] = {
    "accuracy": "accuracy over all windows",
    "near_accuracy": f"accuracy within {NEAR_EVENT_S:g} s of the event",
}


def display_table(results: pd.DataFrame, score: str) -> pd.DataFrame:
    """One score (``accuracy`` or ``near_accuracy``) as "mean ± sd" text per held-out location
    and preset, a column per model (what the Models page and locations.md show)."""
    table = summary_table(results)
    shown = pd.DataFrame(
        {
            "held-out location": table["held_out"].astype(int),
            "preset": table["preset"],
            "runs": table["runs"].astype(int),
            **{MODEL_TITLES[model]: [_cell(row, f"{model}_{score}") for _, row in table.iterrows()] for model in MODELS},
        }
    )
    return shown


def locations_markdown(results: pd.DataFrame) -> str:
    """The summary as two Markdown tables (all windows; within NEAR_EVENT_S of the event)."""
    lines = ["# Leave one location out", ""]
    if summary_table(results).empty:
        return "\n".join([*lines, "No finished run yet.", ""])
    for score, title in SCORE_TITLES.items():
        shown = display_table(results, score)
        lines += [f"## {title.capitalize()} (mean ± sd over seeds)", ""]
        lines.append("| " + " | ".join(shown.columns) + " |")
        lines.append("|" + "---|" * len(shown.columns))
        lines += ["| " + " | ".join(str(value) for value in row) + " |" for row in shown.itertuples(index=False)]
        lines.append("")
    return "\n".join(lines)


def _write(out_dir: Path, rows: list[dict[str, Any]], planned: int, started: float, interrupted: bool = False) -> pd.DataFrame:
    results = pd.DataFrame(rows, columns=list(LOCATION_COLUMNS)).sort_values(["held_out", "preset", "seed"]).reset_index(drop=True)
    results["error"] = results["error"].astype(object).fillna("")
    atomic_write_text(out_dir / LOCATIONS_CSV, results.to_csv(index=False))
    atomic_write_text(out_dir / LOCATIONS_MD, locations_markdown(results))
    finished = int((results["error"] == "").sum())
    summary = {
        "split": "location", "runs_planned": planned, "runs_finished": finished, "runs_failed": len(results) - finished,
        "complete": len(results) == planned and not interrupted, "seconds": round(time.perf_counter() - started, 1),
        "near_event_s": NEAR_EVENT_S,
    }  # fmt: skip
    atomic_write_text(out_dir / LOCATIONS_JSON, json.dumps(summary, indent=2) + "\n")
    return results


def run_location_split(
    data: DataSpec,
    recording_ids: Sequence[int],
    out_dir: Path,
    *,
    presets: Sequence[str] = DEFAULT_PRESETS,
    seeds: int = 3,
    epochs: int | None = None,
    jobs: int | None = None,
    force: bool = False,
    on_done: Callable[[dict[str, Any], int, int], None] | None = None,
    as_shipped: bool = False,
    overrides: dict[str, Any] | None = None,
) -> pd.DataFrame:
    """Every held-out location x preset x seed, in parallel processes; the results files are
    rewritten as runs finish (a stopped sweep leaves a readable partial table)."""
    out_dir = Path(out_dir)
    require_empty_folder(out_dir, force, "leave-one-location-out results")
    cores = usable_cores()
    workers = max(1, min(jobs or cores, cores))
    runs = plan_runs(
        data, recording_ids, presets, seeds, epochs, threads=max(1, cores // workers), as_shipped=as_shipped, overrides=overrides
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    started = time.perf_counter()

    def finished(row: dict[str, Any]) -> None:
        rows.append(row)
        _write(out_dir, rows, len(runs), started)
        if on_done:
            on_done(row, len(rows), len(runs))

    def failed(run: LocationRun, error: Exception) -> dict[str, Any]:
        return {"held_out": run.held_out, "preset": run.preset, "seed": run.seed, "error": str(error)}

    try:
        if workers == 1:
            for run in runs:
                try:
                    finished(run_one(run))
                except IntentError as error:
                    finished(failed(run, error))
        else:
            with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
                futures = {pool.submit(run_one, run): run for run in runs}
                for future in as_completed(futures):
                    try:
                        finished(future.result())
                    except IntentError as error:
                        finished(failed(futures[future], error))
    except KeyboardInterrupt:
        _write(out_dir, rows, len(runs), started, interrupted=True)
        raise
    return _write(out_dir, rows, len(runs), started)


def read_location_results(folder: Path | str) -> pd.DataFrame | None:
    """A results folder's locations.csv, or None when it holds none (or an unreadable one)."""
    path = Path(folder) / LOCATIONS_CSV
    if not path.is_file():
        return None
    try:
        results = pd.read_csv(path, keep_default_na=True)
    except (OSError, ValueError, pd.errors.ParserError):
        return None
    if not {"held_out", "preset", "seed", "error"} <= set(results.columns):
        return None
    for column in LOCATION_COLUMNS:  # a file written before a column was added has it empty
        if column not in results.columns:
            results[column] = np.nan
    results["error"] = results["error"].astype(object).fillna("").astype(str)
    return results
