"""Training windows/s at a fixed 1 and 2 threads and with the measured choice, idle and busy.

Run: ``.venv/bin/python -m benchmarks.bench_train_threads [--windows 1024] [--epochs 3]``.
Targets (issue 31), beside one busy process: the measured relu run at >= 0.8x its best 1-thread
rate, and relu >= 0.7x tanh; idle, no worse than the fixed counts. Every figure is a whole
:func:`train_model` run (every epoch, with its validation) on random windows of the paper's
base model; the baseline in the same run is the fixed 1-thread rate. ``--busy`` runs beside
that many processes spinning on a core each.
"""

from __future__ import annotations

import argparse
import time

import torch

from benchmarks.bench_model import _random_windows
from benchmarks.bench_playback_speeds import beside_busy
from intent_core.model.network import ModelConfig
from intent_core.model.settings import TrainConfig
from intent_core.model.training import train_model


def _rate(activation: str, threads: int, measured: bool, windows: int, epochs: int) -> tuple[float, list[int]]:
    train, val = _random_windows(windows), _random_windows(windows // 8)
    torch.set_num_threads(threads)
    config = ModelConfig(input_size=11, activation=activation)  # the paper's base: 3 layers of 128
    started = time.perf_counter()
    trained = train_model(train, val, config, TrainConfig(epochs=epochs, seed=0), choose_threads=measured)
    return windows * epochs / (time.perf_counter() - started), [record.threads or threads for record in trained.history]


def main() -> None:
    """Print windows/s per activation and thread mode, idle and busy, with the bars' ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--windows", type=int, default=1024)
    parser.add_argument("--epochs", type=int, default=3)
    parser.add_argument("--busy", type=int, nargs="*", default=[0, 1], help="busy processes beside, one run each")
    args = parser.parse_args()
    modes = {"1 thread": (1, False), "2 threads": (2, False), "measured": (2, True)}
    best_one: dict[str, float] = {}
    print(f"{args.windows} windows x {args.epochs} epochs, the base 3x128 LSTM, 11 inputs; windows/s")
    for busy_count in args.busy:
        with beside_busy(busy_count):
            rates: dict[tuple[str, str], float] = {}
            print(f"-- {busy_count} busy process(es) beside")
            for activation in ("relu", "tanh"):
                for mode, (threads, measured) in modes.items():
                    rate, counts = _rate(activation, threads, measured, args.windows, args.epochs)
                    rates[activation, mode] = rate
                    chosen = f"  (epochs at {counts})" if measured else ""
                    print(f"{activation:>5} {mode:>9}: {rate:7.0f}{chosen}")
            for activation in ("relu", "tanh"):
                one = rates[activation, "1 thread"]
                best_one[activation] = max(best_one.get(activation, 0.0), one)
                measured = rates[activation, "measured"]
                print(
                    f"{activation}: measured / 1 thread = {measured / one:.2f}, / the best 1-thread rate so far = {measured / best_one[activation]:.2f}"
                )
            print(f"measured relu / tanh = {rates['relu', 'measured'] / rates['tanh', 'measured']:.2f}")


if __name__ == "__main__":
    main()
