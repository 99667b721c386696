"""A model at bigger junctions than it trained on (#28): the sample's crossing and T-junction with
their lanes ending 1.6 and 2.2 times as far from the centre, as larger real junctions have them.

Run: ``.venv/bin/python -m benchmarks.bench_sizes [--model DIR] [--turn-bias-scale 0]`` (about 40 s).
The generated training junctions end their lanes 9-12 m from the centre, so a turn begins less
than 2.5 s before its event (``bench_cues``), and where drivers do not move over before a turn
(``--turn-bias-scale 0``) the 2 s horizon leaves little to read. At a bigger junction the turn
takes longer and shows in the heading before a window ends. Prints, per junction and size (its
view grown by the same metres, three recordings each), the model untouched (the shipped one by
default) over all windows and within 3 s of the event, its networks alone, the trees on its
inputs, the kinematic rule and the majority class, on the same windows. Size 1 is the sample's
own junction, the baseline of the same run (its recordings are the sample's 1-3 and 4-6, seen in
training).
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

from benchmarks.bench_noise import score_cell
from intent_core.experiments.runs import DataSpec, evaluate_model
from intent_core.model.checkpoint import IntentModel
from intent_core.model.fitted_baselines import NETWORKS_ALONE, TREES_ON_INPUTS
from intent_core.model.metrics import NEAR_EVENT_S
from intent_core.sample import generate_sample
from intent_core.sample.geometry import SAMPLE_LOCATIONS, Location
from intent_core.workspace import SHIPPED_MODELS_DIR

SIZES = (1.0, 1.6, 2.2)
"""How many times as far from the centre the lanes end (the junction's radius)."""


def scaled(location: Location, size: float, location_id: int) -> Location:
    """``location`` with its junction radius times ``size`` and its view grown by the same metres each side."""
    grown_m = location.junction_radius_m * (size - 1.0)
    return replace(
        location,
        location_id=location_id,
        name=f"{location.name}, x{size:g}",
        junction_radius_m=location.junction_radius_m * size,
        view_width_m=location.view_width_m + 2 * grown_m,
        view_height_m=location.view_height_m + 2 * grown_m,
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--model", type=Path, default=SHIPPED_MODELS_DIR / "intent-base")
    parser.add_argument("--turn-bias-scale", type=float, default=1.0, help="0: no driver moves over within the lane before a turn")
    args = parser.parse_args()
    model = IntentModel.load(args.model)
    locations = tuple(
        location if size == 1.0 else scaled(location, size, 200 + 10 * number + index)
        for number, size in enumerate(SIZES)
        for index, location in enumerate(SAMPLE_LOCATIONS)
    )
    print(f"{args.model.name}, untouched; turn bias scale {args.turn_bias_scale:g}; all windows / within {NEAR_EVENT_S:g} s")
    print(
        f"{'junction':40s} {'radius':>7s} {'windows':>8s} {'model':>14s} {'networks':>14s} {'trees':>14s} {'kinematic':>14s} {'majority':>8s}"
    )
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        generate_sample(folder, locations=locations, turn_bias_scale=args.turn_bias_scale)
        spec = DataSpec(folder, label_source="auto", workspace=folder / "workspace")
        for number, location in enumerate(locations):
            result = evaluate_model(model, spec, [3 * number + 1, 3 * number + 2, 3 * number + 3], folder=args.model)
            test, baselines = result["test"], result.get("baselines", {})
            cells = [score_cell(test), *(score_cell(baselines.get(name)) for name in (NETWORKS_ALONE, TREES_ON_INPUTS, "kinematic"))]
            majority = baselines.get("majority", {}).get("accuracy", float("nan"))
            print(
                f"{location.name:40s} {location.junction_radius_m:5.1f} m {test['n']:8,d} "
                + " ".join(f"{c:>14s}" for c in cells)
                + f" {majority:8.3f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
