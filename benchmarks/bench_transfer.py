"""Junctions a model never saw (#28): leave one location out over the sample's two locations and
the generated layouts (a skewed crossing, a Y-junction, a narrow T-junction), and the transfer
preset against the best one at locations seen in training.

Run: ``.venv/bin/python -m benchmarks.bench_transfer [--presets transfer] [--seeds 3] [--out DIR]``
(about 30 minutes on 2 cores for the transfer preset's 15 runs, one network each, each training
recording read twice; ``--turn-move-share
0.5`` on junctions where only half the turning drivers move over before their turn; ``--measured 1``
trains and tests on the same recordings with a tracker's errors, ``--set measurement_noise=0``
trains the preset without its own errors in training; ``--as-shipped``
trains the preset's own 3 networks per run instead, about 35 minutes; ``--seen
best,transfer`` adds the sample's own split, about 20 and 3 minutes: both presets as they ship,
3 networks each). The junction folder is generated once into
``DIR/junctions`` (the sample's recordings 1-6 exactly, then 3 recordings per layout).

Prints the leave-one-location-out table (mean ± sd over seeds per held-out location, the network
and the baselines on its own windows) and the issue's bars: per held-out location, the transfer
preset at least 0.85 within 3 s of the event and 0.70 over all windows, and ahead of the trees on
both input sets and of the kinematic rule; on the seen locations, within 0.02 of the best preset.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from intent_core.experiments import DataSpec, train_and_evaluate
from intent_core.experiments.locations import MODELS, display_table, run_location_split, summary_table
from intent_core.experiments.measured import write_measured
from intent_core.model.fitted_baselines import TREES_ON_INPUTS
from intent_core.model.metrics import NEAR_EVENT_S, accuracy_within
from intent_core.model.presets import PRESETS
from intent_core.sample import generate_sample
from intent_core.sample.geometry import INTERSECTION_LOCATIONS

NEAR_BAR = 0.85
ALL_BAR = 0.70
SEEN_TOLERANCE = 0.02
SAMPLE_TRAIN, SAMPLE_TEST = [1, 2, 4, 5], [3, 6]


def move_suffix(turn_move_share: float) -> str:
    """What the folders of junctions with only ``turn_move_share`` of the turners moving over add to their names."""
    return "" if turn_move_share == 1.0 else f"-move{turn_move_share:g}"


def junction_folder(out: Path, turn_move_share: float = 1.0) -> Path:
    """The sample's locations and the generated layouts, 3 recordings each (generated once); with
    ``turn_move_share`` below 1, the same vehicles with only that share of the turning drivers
    moving over before their turn (``junctions-move<share>``)."""
    folder = out / f"junctions{move_suffix(turn_move_share)}"
    if not (folder / "splits.json").is_file():
        started = time.perf_counter()
        generate_sample(folder, locations=INTERSECTION_LOCATIONS, turn_move_share=turn_move_share)
        print(f"generated {folder} in {time.perf_counter() - started:.0f} s", flush=True)
    return folder


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--presets", default="transfer")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--as-shipped", action="store_true", help="each run trains the preset's own ensemble (3 networks), not one network")
    parser.add_argument("--out", type=Path, default=Path("data/workspace/bench_transfer"))
    parser.add_argument(
        "--seen",
        default="",
        help="also train these presets (e.g. best,transfer) on the sample's split 1,2,4,5 / 3,6: locations seen in training",
    )
    parser.add_argument(
        "--measured",
        type=float,
        default=0.0,
        help="train and test on the junctions' recordings with a tracker's errors at this level for every track "
        "(intent_core.model.noise; default 0, the exact recordings)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a setting that replaces the preset's in every run, e.g. measurement_noise=0 (repeatable)",
    )
    parser.add_argument(
        "--turn-move-share",
        type=float,
        default=1.0,
        help="the share of turning drivers who move over before their turn (default 1, every one; real drivers do not all)",
    )
    args = parser.parse_args()
    folder = junction_folder(args.out, args.turn_move_share)
    suffix = move_suffix(args.turn_move_share)
    if args.measured:
        exact, folder = folder, folder.with_name(f"{folder.name}-measured{args.measured:g}")
        suffix += f"-measured{args.measured:g}"
        if not folder.is_dir():
            write_measured(exact, folder, args.measured)
    overrides = {name: float(value) for name, value in (item.split("=", 1) for item in args.set)}
    suffix += "".join(f"-{name}{value:g}" for name, value in sorted(overrides.items()))
    data = DataSpec(folder, label_source="auto", workspace=args.out / "workspace")
    ids = list(range(1, 3 * len(INTERSECTION_LOCATIONS) + 1))
    started = time.perf_counter()

    def done(row: dict, finished: int, total: int) -> None:
        print(f"[{finished}/{total}, {time.perf_counter() - started:.0f} s] location {row['held_out']} {row['preset']} "
              f"seed {row['seed']}: {row.get('lstm_accuracy', float('nan')):.3f} {row.get('error') or ''}", flush=True)  # fmt: skip

    results = run_location_split(
        data,
        ids,
        args.out / f"locations{suffix}",
        presets=args.presets.split(","),
        seeds=args.seeds,
        jobs=1,
        force=True,
        on_done=done,
        as_shipped=args.as_shipped,
        overrides=overrides,
    )
    for score in ("accuracy", "near_accuracy"):
        print(f"\n{score} (mean ± sd over {args.seeds} seeds)")
        print(display_table(results, score).to_string(index=False))
    summary = summary_table(results)
    print("\nbars (transfer):")
    for row in summary[summary["preset"] == "transfer"].itertuples():
        values = row._asdict()
        near, overall = values["lstm_near_accuracy_mean"], values["lstm_accuracy_mean"]
        rivals = {m: values[f"{m}_accuracy_mean"] for m in MODELS if m in ("trees", TREES_ON_INPUTS, "kinematic")}
        behind = [m for m, value in rivals.items() if value >= overall]
        print(f"  location {row.held_out}: within {NEAR_EVENT_S:g} s {near:.3f} ({'ok' if near >= NEAR_BAR else 'missed'}), "
              f"all windows {overall:.3f} ({'ok' if overall >= ALL_BAR else 'missed'}), "
              f"ahead of {', '.join(rivals)}: {'ok' if not behind else 'missed (' + ', '.join(behind) + ')'}")  # fmt: skip
    if args.seen:
        scores = {}
        for name in args.seen.split(","):
            run = train_and_evaluate(DataSpec(folder, label_source="auto"), SAMPLE_TRAIN, SAMPLE_TEST, PRESETS[name].settings, preset=name)
            test = run.metrics["test"]
            scores[name] = test["accuracy"]
            print(f"seen locations, {name}: accuracy {test['accuracy']:.3f}, within {NEAR_EVENT_S:g} s "
                  f"{accuracy_within(test['earliness'], NEAR_EVENT_S):.3f} ({run.seconds:.0f} s)", flush=True)  # fmt: skip
        if {"best", "transfer"} <= set(scores):
            gap = scores["transfer"] - scores["best"]
            print(
                f"  bar: transfer within {SEEN_TOLERANCE} of best over all windows: {gap:+.3f} ({'ok' if gap >= -SEEN_TOLERANCE else 'missed'})"
            )


if __name__ == "__main__":
    main()
