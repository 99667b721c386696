"""How a model holds on measured tracks (#28): the same recordings with a tracker's errors.

Run: ``.venv/bin/python -m benchmarks.bench_noise [--model DIR ...] [--data DIR --test 3,6]``
(about a minute a model). The generated recordings are exact: a vehicle's heading is the way it
drives, so its velocity across its heading (``latVelocity``) is 0, and nothing it reads carries an
error. A real recording is measured. Prints, per model (the shipped one by default; repeat
``--model`` to compare), per version of the test recordings, the model over all windows and within
3 s of the event, its networks alone, the trees on its inputs and the kinematic rule (both saved
with the model), on the same windows. The exact recordings are the baseline of the same run; then
every track measured at a level of ``intent_core.model.noise`` (1: positions within a decimetre,
headings within a degree or two), and single columns alone with white noise. The labels are the
exact recordings' in every row (the maneuvers happened as they did), so only the model's inputs
change.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from intent_core.data.recording import Recording
from intent_core.experiments.runs import DataSpec, windows_of
from intent_core.model.checkpoint import IntentModel
from intent_core.model.fitted_baselines import NETWORKS_ALONE, TREES_ON_INPUTS, FittedBaselines
from intent_core.model.junction import with_junction_columns
from intent_core.model.metrics import NEAR_EVENT_S, accuracy_within, classification_metrics
from intent_core.model.noise import with_measurement_noise
from intent_core.workspace import SAMPLE_DATA_DIR, SHIPPED_MODELS_DIR

NOISE_SEED = 7


def _white(column: str, deviation: float) -> Callable[[Recording], Recording]:
    def perturb(recording: Recording) -> Recording:
        tracks = recording.tracks.copy()
        rng = np.random.default_rng([NOISE_SEED, recording.recording_id])
        tracks[column] = (tracks[column].to_numpy(dtype=np.float64) + rng.normal(0.0, deviation, len(tracks))).astype(tracks[column].dtype)
        return replace(recording, tracks=tracks)

    return perturb


def _measured(level: float) -> Callable[[Recording], Recording]:
    return lambda recording: with_measurement_noise(recording, level, NOISE_SEED, spread=False)


VERSIONS: dict[str, Callable[[Recording], Recording]] = {
    "exact (the baseline)": lambda recording: recording,
    "measured, level 0.5": _measured(0.5),
    "measured, level 1": _measured(1.0),
    "measured, level 2": _measured(2.0),
    "latVelocity alone, white 0.02 m/s": _white("latVelocity", 0.02),
    "latVelocity alone, white 0.1 m/s": _white("latVelocity", 0.1),
    "heading alone, white 1 degree": _white("heading", 1.0),
    "latAcceleration alone, white 0.3 m/s2": _white("latAcceleration", 0.3),
}


def score_cell(metrics: dict | None) -> str:
    """ "all windows / within 3 s" of a metrics block, "-" for none."""
    if not metrics:
        return "-"
    near = accuracy_within(metrics.get("earliness", []), NEAR_EVENT_S)
    return f"{metrics['accuracy']:.3f} / {float('nan') if near is None else near:.3f}"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--model", type=Path, action="append", help="model folder (repeatable; default the shipped model)")
    parser.add_argument("--data", type=Path, default=SAMPLE_DATA_DIR)
    parser.add_argument("--test", default="3,6")
    args = parser.parse_args()
    folders = args.model or [SHIPPED_MODELS_DIR / "intent-base"]
    test_ids = [int(part) for part in args.test.split(",")]
    spec = DataSpec(args.data, label_source="auto")
    for folder in folders:
        model = IntentModel.load(folder)
        noise = model.training.measurement_noise if model.training else 0.0
        baselines = FittedBaselines.load(folder)
        # Exact recordings once; each version perturbs them, then the junction columns are measured on the result.
        exact = spec.labelled(test_ids, model.window.frame_rate_hz)
        print(
            f"\n{folder} ({model.window.feature_set} inputs, trained with measurement noise {noise:g}); all windows / within {NEAR_EVENT_S:g} s"
        )
        print(f"{'test recordings ' + args.test:40s} {'windows':>8s} {'model':>14s} {'networks':>14s} {'trees':>14s} {'kinematic':>14s}")
        for name, perturb in VERSIONS.items():
            labelled = []
            for recording, labels in exact:
                measured = perturb(recording)
                if model.window.needs_roadmap:
                    measured = with_junction_columns(measured, spec.junction_roadmap_for(measured))
                labelled.append((measured, labels))
            windows = windows_of(labelled, model.window)
            networks, trees = model.predict_parts(windows.features)
            scores = {
                "model": classification_metrics(windows.label, model.blend(networks, trees), windows.time_to_event_s),
                NETWORKS_ALONE: classification_metrics(windows.label, networks, windows.time_to_event_s) if trees is not None else None,
            }
            fitted = baselines.metrics(windows, model.window) if baselines is not None else {}
            cells = [
                score_cell(scores["model"]),
                score_cell(scores[NETWORKS_ALONE]),
                score_cell(fitted.get(TREES_ON_INPUTS)),
                score_cell(fitted.get("kinematic")),
            ]
            print(f"{name:40s} {len(windows):8,d} " + " ".join(f"{cell:>14s}" for cell in cells), flush=True)


if __name__ == "__main__":
    main()
