"""Model quality: both presets against the three baselines on the bundled sample, per earliness bin.

Run: ``.venv/bin/python -m benchmarks.bench_presets [--presets paper,best] [--train 1,2,4,5 --test 3,6]``
(about 2 minutes for the paper preset and 5 for the best one on 2 cores). The baselines are
trained and scored on each preset's own windows. Prints the issue's bars for the best preset:
accuracy at least the trees' over all windows, at least the trees' minus 0.02 in every bin with
30 or more windows, and at least 0.90 within 3 s of the event.
"""

from __future__ import annotations

import argparse
import time

from intent_core.experiments import DataSpec, train_and_evaluate
from intent_core.model.metrics import accuracy_within, baselines_of
from intent_core.model.presets import PRESETS
from intent_core.workspace import SAMPLE_DATA_DIR

MIN_BIN_WINDOWS = 30
BIN_TOLERANCE = 0.02
WITHIN_S = 3.0


def _ids(text: str) -> list[int]:
    return [int(part) for part in text.split(",")]


def _within(block: dict, seconds: float) -> float:
    return accuracy_within(block["earliness"], seconds) or 0.0


def _row(name: str, block: dict) -> str:
    bins = " ".join(f"{b['accuracy']:.3f}" for b in block["earliness"] if b["n"])
    return f"  {name:<10} acc {block['accuracy']:.3f}  F1 {block['macro_f1']:.3f}  within {WITHIN_S:g} s {_within(block, WITHIN_S):.3f} | {bins}"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--presets", default="paper,best")
    parser.add_argument("--train", type=_ids, default=[1, 2, 4, 5])
    parser.add_argument("--test", type=_ids, default=[3, 6])
    args = parser.parse_args()
    for name in args.presets.split(","):
        preset = PRESETS[name]
        started = time.perf_counter()
        result = train_and_evaluate(DataSpec(SAMPLE_DATA_DIR), args.train, args.test, preset.settings, preset=name)
        metrics, baselines = result.metrics, baselines_of(result.metrics)
        test, trees = metrics["test"], baselines["trees"]
        edges = " ".join(
            f"{b['from_s']:g}-{b['to_s']:g}s" if b["to_s"] is not None else f">{b['from_s']:g}s" for b in test["earliness"] if b["n"]
        )
        print(f"preset {name}: {metrics['epochs_run']} epochs in {time.perf_counter() - started:.0f} s; bins {edges}")
        print(_row("LSTM", test))
        for baseline, block in baselines.items():
            print(_row(baseline, block))
        gaps = [
            (b["from_s"], b["accuracy"] - t["accuracy"])
            for b, t in zip(test["earliness"], trees["earliness"], strict=True)
            if b["n"] >= MIN_BIN_WINDOWS
        ]
        failing = [f"{start:g} s ({gap:+.3f})" for start, gap in gaps if gap < -BIN_TOLERANCE]
        print(f"  bars: overall vs trees {test['accuracy'] - trees['accuracy']:+.3f} ({'ok' if test['accuracy'] >= trees['accuracy'] else 'missed'}); "
              f"bins within {BIN_TOLERANCE} of the trees: {'ok' if not failing else 'missed at ' + ', '.join(failing)}; "
              f"within {WITHIN_S:g} s {_within(test, WITHIN_S):.3f} ({'ok' if _within(test, WITHIN_S) >= 0.90 else 'missed'})")  # fmt: skip


if __name__ == "__main__":
    main()
