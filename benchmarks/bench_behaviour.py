"""Which drivers a model learns from (#28): leave one location out, trained on junctions where a
share of the turning drivers move over before their turn, and scored at the held-out junction
under every share, the same vehicles each time.

Run: ``.venv/bin/python -m benchmarks.bench_behaviour [--train-move-shares 1,0.5]
[--test-move-shares 1,0.5,0] [--seeds 1] [--out DIR]`` (about 5 minutes per training share and
seed on 2 cores: 5 runs of one network, each about a minute). The junction folders are ``bench_transfer``'s
(``DIR/junctions``, ``DIR/junctions-move0.5``, ...), generated once.

The move over (0.25-0.6 m towards the turn within the lane) is the cue the generator's drivers
give long before a turn. Real drivers give it more or less; a model trained where every driver
gives it may lean on it. Per training share and held-out location, the transfer preset (its one
network and its trees), its network alone and its trees alone, over all windows and within 3 s
of the event, on each test share; then the means over the held-out locations. Each run's rows
are also written to ``DIR/behaviour-train<shares>.jsonl`` (begun anew by each run).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from benchmarks.bench_transfer import junction_folder
from intent_core.experiments import DataSpec, train_and_evaluate
from intent_core.experiments.locations import plan_runs
from intent_core.experiments.runs import windows_of
from intent_core.model.metrics import NEAR_EVENT_S, accuracy_within, classification_metrics
from intent_core.model.presets import PRESETS
from intent_core.sample.geometry import INTERSECTION_LOCATIONS
from intent_core.threads import configure_torch

PARTS = ("model", "network", "trees")


def _shares(text: str) -> list[float]:
    return [float(part) for part in text.split(",") if part.strip()]


def _scores(labels: np.ndarray, probabilities: np.ndarray, time_to_event_s: np.ndarray) -> tuple[float, float]:
    """Accuracy over all windows and within NEAR_EVENT_S of the event."""
    metrics = classification_metrics(labels, probabilities, time_to_event_s)
    near = accuracy_within(metrics["earliness"], NEAR_EVENT_S)
    return float(metrics["accuracy"]), float("nan") if near is None else float(near)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--train-move-shares", type=_shares, default=[1.0, 0.5])
    parser.add_argument("--test-move-shares", type=_shares, default=[1.0, 0.5, 0.0])
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("data/workspace/bench_transfer"))
    args = parser.parse_args()
    configure_torch(threads=1)
    specs = {
        share: DataSpec(junction_folder(args.out, share), label_source="auto", workspace=args.out / "workspace")
        for share in sorted(set(args.train_move_shares) | set(args.test_move_shares), reverse=True)
    }
    ids = list(range(1, 3 * len(INTERSECTION_LOCATIONS) + 1))
    rows: list[dict] = []
    # One file per set of training shares, begun anew: two shares can run side by side.
    log = args.out / f"behaviour-train{'-'.join(f'{share:g}' for share in args.train_move_shares)}.jsonl"
    log.write_text("")
    started = time.perf_counter()
    for train_share in args.train_move_shares:
        for run in plan_runs(specs[train_share], ids, ["transfer"], args.seeds):
            settings = PRESETS["transfer"].settings.with_values({"seed": run.seed, "ensemble": 1})
            model = train_and_evaluate(run.data, run.train_ids, run.test_ids, settings, preset="transfer").model
            window = model.window
            row: dict = {"train_move_share": train_share, "held_out": run.held_out, "seed": run.seed}
            for test_share, spec in specs.items():
                if test_share not in args.test_move_shares:
                    continue
                test = windows_of(spec.labelled(run.test_ids, window.frame_rate_hz, junction=True), window)
                networks, trees = model.predict_parts(test.features)  # each part once; the model is their blend
                row[f"{test_share:g}:model"] = _scores(test.label, model.blend(networks, trees), test.time_to_event_s)
                row[f"{test_share:g}:network"] = _scores(test.label, networks, test.time_to_event_s)
                row[f"{test_share:g}:trees"] = (math.nan, math.nan) if trees is None else _scores(test.label, trees, test.time_to_event_s)
            rows.append(row)
            with log.open("a") as handle:
                handle.write(json.dumps(row) + "\n")
            print(f"[{time.perf_counter() - started:.0f} s] trained on share {train_share:g}, held out {run.held_out}, seed {run.seed}: "
                  + ", ".join(f"{key} {row[key][0]:.3f}/{row[key][1]:.3f}" for key in row if ":" in key), flush=True)  # fmt: skip
    print(f"\nmeans over the held-out locations, all windows / within {NEAR_EVENT_S:g} s of the event")
    header = "trained on share   tested on share " + "".join(f"{part:>16}" for part in PARTS)
    print(header)
    for train_share in args.train_move_shares:
        mine = [row for row in rows if row["train_move_share"] == train_share]
        for test_share in args.test_move_shares:
            cells = []
            for part in PARTS:
                values = np.array([row[f"{test_share:g}:{part}"] for row in mine])
                cells.append(f"{np.nanmean(values[:, 0]):.3f} / {np.nanmean(values[:, 1]):.3f}")
            print(f"{train_share:>16g}   {test_share:>15g} " + "".join(f"{cell:>16}" for cell in cells))


if __name__ == "__main__":
    main()
