"""A model at the generated roundabouts (#28), and what the 2 s horizon leaves to read there.

Run: ``.venv/bin/python -m benchmarks.bench_roundabouts [--model DIR]`` (about 1 minute). Writes
the five generated roundabouts (``sample --locations 106,...,110``, three recordings each) to a
scratch folder and prints, per roundabout, the model untouched (the shipped one by default) over
all windows and within 3 s of the event, beside the trees on its inputs (saved with the model),
the kinematic rule and the majority class on the same windows.

Then the cap (``intent_core.experiments.roundabouts.state_cap``): trees on the window's last
frame fitted on the roundabout's first two recordings, on every window, against fitted on the
windows within 3 s of the event only (told that the vehicle is about to leave), both scored on the
third recording's windows within 3 s. Where the first is far below the second, the vehicles about
to leave look like the ones passing by, and no model trained on such recordings reads more.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from intent_core.experiments.roundabouts import state_cap
from intent_core.experiments.runs import DataSpec, evaluate_model, windows_of
from intent_core.model.checkpoint import IntentModel
from intent_core.model.metrics import NEAR_EVENT_S, accuracy_within
from intent_core.sample import generate_sample
from intent_core.sample.geometry import ROUNDABOUT_LOCATIONS
from intent_core.workspace import SHIPPED_MODELS_DIR


def _near(metrics: dict) -> float:
    value = accuracy_within(metrics.get("earliness", []), NEAR_EVENT_S)
    return float("nan") if value is None else value


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--model", type=Path, default=SHIPPED_MODELS_DIR / "intent-base")
    args = parser.parse_args()
    model = IntentModel.load(args.model)
    print(f"{args.model.name} ({model.window.feature_set} inputs), untouched; all windows / within {NEAR_EVENT_S:g} s of the event")
    print(f"{'roundabout':44s} {'windows':>8s} {'model':>13s} {'trees':>13s} {'kinematic':>13s} {'majority':>9s}")
    caps = []
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        generate_sample(folder, locations=ROUNDABOUT_LOCATIONS)
        spec = DataSpec(folder, label_source="auto", workspace=folder / "workspace")
        for number, location in enumerate(ROUNDABOUT_LOCATIONS):
            ids = [3 * number + 1, 3 * number + 2, 3 * number + 3]
            result = evaluate_model(model, spec, ids, folder=args.model)
            test, baselines = result["test"], result.get("baselines", {})
            cells = [f"{test['accuracy']:.3f} / {_near(test):.3f}"]
            for name in ("trees_inputs", "kinematic"):
                metrics = baselines.get(name)
                cells.append(f"{metrics['accuracy']:.3f} / {_near(metrics):.3f}" if metrics else "-")
            majority = baselines.get("majority", {}).get("accuracy", float("nan"))
            print(
                f"{location.location_id} {location.name:40s} {test['n']:8,d} {cells[0]:>13s} {cells[1]:>13s} {cells[2]:>13s} {majority:9.3f}",
                flush=True,
            )
            train = windows_of(spec.labelled(ids[:2], model.window.frame_rate_hz, junction=True), model.window)
            held = windows_of(spec.labelled(ids[2:], model.window.frame_rate_hz, junction=True), model.window)
            caps.append((location, state_cap(train, held)))
    print(f"\nwithin {NEAR_EVENT_S:g} s of the event, trees on the last frame fitted at the same roundabout (recordings 1-2, scored on 3):")
    print(f"{'roundabout':44s} {'windows':>8s} {'every window':>13s} {'near only':>10s}")
    for location, cap in caps:
        print(f"{location.location_id} {location.name:40s} {cap.n:8,d} {cap.every_window:13.3f} {cap.near_only:10.3f}")


if __name__ == "__main__":
    main()
