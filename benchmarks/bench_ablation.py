"""Ablation sweep wall time: the local engine (processes) against Ray (a local instance).

Run: ``.venv/bin/python -m benchmarks.bench_ablation [--variants base,tanh,layers_2,window_25]
[--seeds 1] [--epochs 2] [--ray-cpus N]``. Both engines run the same variants, seeds and data (the
bundled sample, recordings 1, 2, 4, 5 for training and 3, 6 for testing) one after the other in
this process, each into a fresh folder, and must give the same test accuracies. The figures are
the sweep's wall time for each, Ray's start-up apart, and Ray's time as a ratio of the local one.

On one machine Ray can only match the process pool: both run one run per core. What a cluster
changes is the number of cores: N nodes of C cores run N x C runs at once, so a sweep of R runs
takes about ceil(R / (N x C)) run times, plus Ray's start-up and the data's trip to the nodes.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import pandas as pd

from intent_core.engine import ray_session
from intent_core.experiments.ablation import run_ablation
from intent_core.experiments.specs import AblationJobSpec
from intent_core.threads import usable_cores
from intent_core.workspace import SAMPLE_DATA_DIR


def sweep(engine: str, variants: tuple[str, ...], seeds: int, epochs: int, folder: Path) -> tuple[float, pd.DataFrame]:
    """(seconds, results) of one sweep on ``engine`` into ``folder``."""
    spec = AblationJobSpec(
        data_dir=str(SAMPLE_DATA_DIR), train_ids=(1, 2, 4, 5), test_ids=(3, 6), workspace=str(folder / "workspace"),
        out_dir=str(folder / engine), epochs=epochs, seeds=seeds, only=variants, engine=engine,
    )  # fmt: skip
    started = time.perf_counter()
    results = run_ablation(spec)
    return time.perf_counter() - started, results


def main() -> int:
    """Print the local and the Ray wall time of the same sweep."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--variants", default="base,tanh,layers_2,window_25")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--epochs", type=int, default=2)
    parser.add_argument("--ray-cpus", type=int, default=usable_cores(), help="CPUs of the local Ray instance (default: this machine's)")
    args = parser.parse_args()
    variants = tuple(name.strip() for name in args.variants.split(","))
    runs = len(variants) * args.seeds
    print(f"{runs} runs ({', '.join(variants)} x {args.seeds} seed(s), {args.epochs} epochs) on {usable_cores()} cores")
    with tempfile.TemporaryDirectory(prefix="bench-ablation-") as scratch:
        folder = Path(scratch)
        # The Parquet cache is filled once beforehand, so neither engine pays for the first parse.
        sweep("local", variants[:1], 1, 1, folder / "warm")
        local_s, local = sweep("local", variants, args.seeds, args.epochs, folder)
        started = time.perf_counter()
        with ray_session(num_cpus=args.ray_cpus):
            ray_start_s = time.perf_counter() - started
            ray_s, on_ray = sweep("ray", variants, args.seeds, args.epochs, folder)
    same = local["test_accuracy"].tolist() == on_ray["test_accuracy"].tolist()
    print(f"local engine (process pool): {local_s:7.1f} s  ({local_s / runs:.1f} s per run)")
    print(f"ray engine (local instance): {ray_s:7.1f} s  ({ray_s / runs:.1f} s per run), plus {ray_start_s:.1f} s to start Ray")
    print(f"ray / local: {ray_s / local_s:.2f} (sweep only), {(ray_s + ray_start_s) / local_s:.2f} (with Ray's start)")
    print(f"same test accuracies on both engines: {'yes' if same else 'NO'}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
