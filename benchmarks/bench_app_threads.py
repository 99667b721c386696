"""The app's model work at 1 and at 2 torch threads, idle and beside a busy process.

Run: ``.venv/bin/python -m benchmarks.bench_app_threads [--model DIR] [--recording 1]``.

What the app's own process runs with a model (``intent_core.threads.APP_TORCH_THREADS``): the
player's stretches (the vehicles of every 5th frame over 11 s, the way ``pack_window`` asks), every
eligible track's timeline (what a click on a vehicle needs), and one batch over the whole recording
(Review's mispredictions). Each is timed with the thread count set in this process; the baseline
in the same run is 2 threads (every core of a 2-core machine, the policy for training). Printed:
seconds and the ratio 2 threads / 1 thread (above 1: one thread is faster). ``--busy 1`` runs the
same beside a process spinning on one core (a user's machine is never idle).
"""

from __future__ import annotations

import argparse
import multiprocessing
import time
from pathlib import Path

import numpy as np

from benchmarks.bench_playback_speeds import _spin


def _timed(threads: int, model_dir: Path, data_dir: Path, recording_id: int) -> dict[str, float]:
    from intent_core.data import find_recording, load_source
    from intent_core.labelling import label_recording
    from intent_core.model.checkpoint import IntentModel
    from intent_core.model.inference import FramePredictions, RecordingPredictor
    from intent_core.roadmap import Roadmap, roadmap_filename
    from intent_core.threads import configure_torch

    configure_torch(threads=threads)
    recording = load_source(find_recording(data_dir, recording_id))
    roadmap = Roadmap.load(data_dir / roadmap_filename(recording.location_id))
    excluded = label_recording(recording, roadmap).labels.set_index("trackId")["excluded"]
    model = IntentModel.load(model_dir)
    predictor = RecordingPredictor(model, recording, excluded, roadmap)
    predictions = FramePredictions(predictor, recording.num_frames)
    started = time.perf_counter()
    for first in range(0, min(recording.num_frames, 1500), 150):  # ten stretches of 6 s ahead, 5 s back
        predictions.window(np.arange(first, min(first + 275, recording.num_frames), 5))
    stretches_s = time.perf_counter() - started
    started = time.perf_counter()
    for track_id in predictor.track_ids.tolist():
        predictions.timeline(int(track_id))
    timelines_s = time.perf_counter() - started
    started = time.perf_counter()
    predictor.frames_probabilities(np.arange(0, recording.num_frames, 5))
    batch_s = time.perf_counter() - started
    return {"ten stretches": stretches_s, "every track's timeline": timelines_s, "whole recording, every 5th frame": batch_s}


def _child(threads: int, model_dir: str, data_dir: str, recording_id: int, queue: multiprocessing.Queue) -> None:
    queue.put(_timed(threads, Path(model_dir), Path(data_dir), recording_id))


def main() -> None:
    """Print each task's seconds at 2 and 1 threads and their ratio, idle and beside busy work."""
    from intent_core.workspace import SAMPLE_DATA_DIR, SHIPPED_MODELS_DIR

    parser = argparse.ArgumentParser()
    parser.add_argument("--model", type=Path, default=SHIPPED_MODELS_DIR / "intent-base")
    parser.add_argument("--data", type=Path, default=SAMPLE_DATA_DIR)
    parser.add_argument("--recording", type=int, default=1)
    parser.add_argument("--busy", type=int, nargs="*", default=[0, 1], help="busy processes beside, one run each")
    args = parser.parse_args()
    context = multiprocessing.get_context("spawn")  # each count in a fresh process: torch's pool is set once
    print("baseline: 2 torch threads; ratio = seconds at 2 threads / seconds at 1 thread")
    for busy_count in args.busy:
        busy = [context.Process(target=_spin, args=(time.monotonic() + 3600,), daemon=True) for _ in range(busy_count)]
        for process in busy:
            process.start()
        try:
            results = {}
            for threads in (2, 1):
                queue = context.Queue()
                child = context.Process(target=_child, args=(threads, str(args.model), str(args.data), args.recording, queue))
                child.start()
                results[threads] = queue.get()
                child.join()
        finally:
            for process in busy:
                process.terminate()
        print(f"-- {busy_count} busy process(es) beside")
        for task in results[1]:
            two, one = results[2][task], results[1][task]
            print(f"{task:>34}: 2 threads {two:6.2f} s, 1 thread {one:6.2f} s, ratio {two / one:5.2f}")


if __name__ == "__main__":
    main()
