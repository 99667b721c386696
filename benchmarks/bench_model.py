"""Model speed on the CPU: training throughput, per-frame inference latency, timeline throughput.

Run: ``.venv/bin/python -m benchmarks.bench_model [--model DIR]``. Target: at most 10 ms median to
predict 50 vehicles at one frame on 2 cores. Baseline in the same run: one window at a time.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks._tiled import tiled_recording
from intent_core.data import Recording
from intent_core.model.checkpoint import IntentModel
from intent_core.model.inference import RecordingPredictor
from intent_core.model.network import IntentLSTM, ModelConfig
from intent_core.model.settings import TrainConfig, WindowConfig
from intent_core.model.training import train_model
from intent_core.model.windows import Standardiser, WindowSet
from intent_core.roadmap import Roadmap, roadmap_filename
from intent_core.workspace import SAMPLE_DATA_DIR, SHIPPED_MODELS_DIR


def _random_windows(count: int, window: int = 20, features: int = 11) -> WindowSet:
    rng = np.random.default_rng(0)
    zeros = np.zeros(count, dtype=np.int64)
    return WindowSet(
        rng.normal(size=(count, window, features)).astype(np.float32),
        rng.integers(0, 3, count),
        zeros,
        np.arange(count),
        zeros,
        np.full(count, 3.0),
        zeros,
        tuple("abcdefghijk"),
    )


def training_throughput(activation: str, count: int = 1024) -> float:
    windows = _random_windows(count)
    started = time.perf_counter()
    train_model(windows, windows.subset(np.arange(0)), ModelConfig(input_size=11, activation=activation), TrainConfig(epochs=1, seed=0))
    return count / (time.perf_counter() - started)


def flops_per_window(config: ModelConfig, steps: int = 20) -> float:
    """Multiply-adds x 2 of one window, forward plus backward (backward = 2x forward: the input and
    the weight gradients), counting the LSTM matrix products and the head."""
    forward, size = 0.0, config.input_size
    for _ in range(config.layers):
        forward += steps * 2 * (size + config.units) * 4 * config.units
        size = config.units
    forward += 2 * size * config.num_classes
    return 3 * forward


def matmul_gflops(size: int = 1024, repeats: int = 20) -> float:
    """The machine's float32 matrix-product rate at the current thread count (a square product)."""
    a, b = torch.randn(size, size), torch.randn(size, size)
    for _ in range(3):
        a @ b
    started = time.perf_counter()
    for _ in range(repeats):
        a @ b
    return 2 * size**3 * repeats / (time.perf_counter() - started) / 1e9


def _roadmap(recording: Recording) -> Roadmap:
    """The sample roadmap of the tiled recording's location (junction-relative models read it)."""
    return Roadmap.load(SAMPLE_DATA_DIR / roadmap_filename(recording.location_id))


def dense_inference(model: IntentModel, peak_gflops: float) -> None:
    """Per-frame inference with about 150 vehicles (issue 31's bars: at most 40 ms for the shipped
    ensemble, 15 ms for one network), for the model and for one of its networks, beside the floor
    the machine's matrix rate sets."""
    import dataclasses

    recording = tiled_recording(1_000_000)
    counts_by_model = {"model": model}
    if model.trees is not None:
        counts_by_model["its networks alone"] = dataclasses.replace(model, trees=None)
    if model.members or model.trees is not None:
        counts_by_model["one network"] = dataclasses.replace(model, members=[], trees=None)
    for name, candidate in counts_by_model.items():
        predictor = RecordingPredictor(candidate, recording, roadmap=_roadmap(recording))
        sampled = np.arange(0, recording.num_frames, 5)
        counts = np.array([len(predictor.visible_at(f)) for f in sampled])
        dense = sampled[(counts >= 140) & (counts <= 160)][:60]
        for frame in dense[:3]:  # warm-up
            predictor.frame_probabilities(int(frame))
        latencies = []
        for frame in dense:
            started = time.perf_counter()
            predictor.frame_probabilities(int(frame))
            latencies.append(time.perf_counter() - started)
        vehicles = int(np.median(counts[(counts >= 140) & (counts <= 160)]))
        networks = 1 + len(candidate.members)
        flops = networks * vehicles * flops_per_window(candidate.network.config, candidate.window.window_frames) / 3  # forward only
        goal_ms = 40 if networks > 1 else 15
        trees = " and its trees" if candidate.trees is not None else ""
        print(
            f"per-frame inference, {vehicles} vehicles, {name} ({networks} network{'s' if networks > 1 else ''}{trees}): "
            f"{statistics.median(latencies) * 1000:6.1f} ms median  (goal <= {goal_ms} ms; {flops / 1e9:.2f} GFLOP, "
            f"at least {flops / peak_gflops / 1e6:.1f} ms at the measured matmul rate)"
        )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--model", type=Path, default=SHIPPED_MODELS_DIR / "intent-base")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved relu/tanh rounds (the median is reported)")
    args = parser.parse_args()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    training_throughput("relu", 256)  # warm-up: first calls allocate and pick kernels
    rates: dict[str, list[float]] = {"relu": [], "tanh": []}
    for _ in range(args.rounds):  # interleaved, so a busy moment on the machine hits both alike
        for activation in rates:
            rates[activation].append(training_throughput(activation))
    relu, tanh = statistics.median(rates["relu"]), statistics.median(rates["tanh"])
    for activation, median in (("relu", relu), ("tanh", tanh)):
        spread = f"{min(rates[activation]):.0f}-{max(rates[activation]):.0f}"
        print(f"training throughput, base 3x128 model ({activation}): {median:7.0f} windows/s (median of {args.rounds}, range {spread})")
    print(f"relu / tanh: {relu / tanh:.2f}  (target >= 0.70; goal 3000 windows/s for relu)")
    flops = flops_per_window(ModelConfig(input_size=11))
    peak = matmul_gflops()
    print(f"FLOPs per window (forward + backward): {flops / 1e6:.1f} M")
    print(
        f"float32 matmul on this machine: {peak:.0f} GFLOP/s; relu training reaches {relu * flops / 1e9:.0f} GFLOP/s = {relu * flops / 1e9 / peak:.0%} of it"
    )
    print(f"  (3000 windows/s would need {3000 * flops / 1e9:.0f} GFLOP/s = {3000 * flops / 1e9 / peak:.0%} of the measured limit)")

    if (args.model / "config.json").is_file():
        model = IntentModel.load(args.model)
        print(f"model: {args.model}")
    else:
        window = WindowConfig()
        network = IntentLSTM(ModelConfig(input_size=len(window.columns)))
        network.eval()
        model = IntentModel(network=network, window=window, standardiser=Standardiser((0.0,) * 11, (1.0,) * 11))
        print("model: untrained base architecture (no shipped model found)")

    recording = tiled_recording(300_000)
    predictor = RecordingPredictor(model, recording, roadmap=_roadmap(recording))
    sampled = np.arange(0, recording.num_frames, 5)
    counts = np.array([len(predictor.visible_at(f)) for f in sampled])
    busy_frames = sampled[(counts >= 45) & (counts <= 55)][:200]
    print(
        f"recording: {len(recording.tracks):,} rows; frames with 45-55 eligible vehicles: {len(busy_frames)} (max per frame {counts.max()})"
    )
    latencies, vehicles = [], []
    for frame in busy_frames:
        started = time.perf_counter()
        result = predictor.frame_probabilities(int(frame))
        latencies.append(time.perf_counter() - started)
        vehicles.append(len(result))
    median_ms = statistics.median(latencies) * 1000
    print(f"per-frame inference, {int(np.median(vehicles))} vehicles (median): {median_ms:6.2f} ms  (target <= 10 ms)")

    dense_inference(model, peak)

    frame = int(busy_frames[0])
    positions = predictor.visible_at(frame)[:50]
    started = time.perf_counter()
    for position in positions:
        predictor._probabilities(np.array([position]), np.array([frame]))
    one_by_one_ms = (time.perf_counter() - started) * 1000
    print(f"baseline, the same 50 vehicles one window at a time: {one_by_one_ms:6.2f} ms  ({one_by_one_ms / median_ms:.1f}x slower)")

    track_ids = predictor.track_ids[:40]
    started = time.perf_counter()
    frames_done = sum(len(predictor.track_timeline(int(track), stride_frames=5)) for track in track_ids)
    seconds = time.perf_counter() - started
    print(f"timelines: {frames_done / seconds:8.0f} predicted frames/s ({len(track_ids)} tracks, stride 5)")


if __name__ == "__main__":
    main()
