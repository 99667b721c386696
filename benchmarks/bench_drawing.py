"""How a model's accuracy holds when the roads are drawn another way (#28): the junction is the
same, its roadmap is not. A new user's roadmap of a new junction is never the one the model's
training roadmaps were: a hand-drawn polygon sits a few decimetres off the lanes, and the paper
drew one box per road for both directions.

Run: ``.venv/bin/python -m benchmarks.bench_drawing [--model DIR] [--data DIR --test 3,6]``
(about 30 s). The labels come from the roadmap as drawn, for every variation (RLA gives the
same ones anyway), so only the model's inputs change. Prints, per variation, the model and the
trees on its inputs (saved with the model) over all windows and within 3 s of the event; the
roadmap as drawn is the baseline of the same run. The view rows cut the test recordings to a
circle around the junction (VIEW_RADIUS_M), so no entry road shows the 30 m its traffic's line is
taken from, with the roadmap drawn four ways. On the bundled sample the last two lines change
the drivers instead: the test recordings generated again with only half the turning drivers
making the move over within the lane before a turn that the generator's drivers make
(``turn_move_share=0.5``), and with none making it (``turn_bias_scale=0``).
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from intent_core.data import load_recording
from intent_core.experiments.drawing import cut_back, moved, one_polygon_per_arm, write_view
from intent_core.experiments.runs import DataSpec, evaluate_model
from intent_core.labelling import label_recording
from intent_core.labelling.labels_csv import write_labels_csv
from intent_core.model.checkpoint import IntentModel
from intent_core.model.junction import JunctionGeometry
from intent_core.model.metrics import NEAR_EVENT_S, accuracy_within
from intent_core.roadmap import Roadmap, roadmap_filename
from intent_core.sample import generate_sample
from intent_core.workspace import SAMPLE_DATA_DIR, SHIPPED_MODELS_DIR

EDGE_M: float = 11.0
"""Where the generated junctions' lanes end and the paths begin to turn (``junction_radius_m``): a
roadmap drawn up to the junction's edge, as an annotator who leaves its box undrawn would draw it
(the generator's polygons reach over its centre)."""
VARIATIONS: dict[str, Callable[[Roadmap], Roadmap]] = {
    "as drawn (the baseline)": lambda roadmap: roadmap,
    "every polygon 0.1 m off (x and y)": lambda roadmap: moved(roadmap, (0.1, 0.1)),
    "every polygon 0.3 m off": lambda roadmap: moved(roadmap, (0.3, 0.3)),
    "every polygon 1 m off": lambda roadmap: moved(roadmap, (1.0, 1.0)),
    "one polygon per arm, both directions": one_polygon_per_arm,
    f"every polygon ending {EDGE_M:g} m from the centre": lambda roadmap: cut_back(roadmap, JunctionGeometry.of(roadmap).centre_m, EDGE_M),
}
FROM_MAP: str = "started from the location's lanelet2 map"
"""The Roads page's "Start from the map" (``roadmap-from-map``), where the data folder has maps."""
VIEW_RADIUS_M: float = 28.0
"""The view of the view rows: a circle this wide around the junction's centre, so no entry
road shows the 30 m before its inner end from which its traffic's line is taken."""
CROPPED: str = f"view {VIEW_RADIUS_M:g} m around the junction"
HALF_MOVED: str = "half the turning drivers moving over"
"""The same, generated with ``turn_move_share=0.5``: the others turn from the lane's centre."""
UNMOVED: str = "drivers not moving over before a turn"
"""The bundled sample's recordings generated again with ``turn_bias_scale=0`` (the generator's
drivers otherwise move 0.25-0.6 m towards the turn within their lane): what is left to read
without that cue, as at a junction whose drivers keep to the lane's centre."""


def _from_map(data_dir: Path, location: int) -> Roadmap | None:
    from intent_core.data.map_roadmap import location_traffic, roadmap_for_location
    from intent_core.errors import IntentError

    try:
        return roadmap_for_location(data_dir, location, traffic=location_traffic(data_dir, location))[0]
    except IntentError:
        return None


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--model", type=Path, default=SHIPPED_MODELS_DIR / "intent-base")
    parser.add_argument("--data", type=Path, default=SAMPLE_DATA_DIR)
    parser.add_argument("--test", default="3,6")
    args = parser.parse_args()
    test_ids = [int(part) for part in args.test.split(",")]
    model = IntentModel.load(args.model)
    recordings = [load_recording(args.data, recording_id) for recording_id in test_ids]
    drawn = {rec.location_id: Roadmap.load(args.data / roadmap_filename(rec.location_id)) for rec in recordings}
    print(f"{args.model.name} ({model.window.feature_set} inputs) on {args.data} recordings {args.test}")
    print(f"{'roadmap':66s} {'model':>7s} {'trees':>7s}   within {NEAR_EVENT_S:g} s: model   trees")
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        labels_csv = _labels_csv(recordings, drawn, folder / "labels.csv")
        from_map = {location: _from_map(args.data, location) for location in drawn}
        cases: dict[str, dict[int, Roadmap]] = {
            name: {loc: variation(rm) for loc, rm in drawn.items()} for name, variation in VARIATIONS.items()
        }
        if all(roadmap is not None for roadmap in from_map.values()):
            cases[FROM_MAP] = {loc: rm for loc, rm in from_map.items() if rm is not None}
        for number, (name, roadmaps) in enumerate(cases.items()):
            paths = _saved(roadmaps, folder / str(number))
            spec = DataSpec(args.data, roadmaps=paths, labels_csvs=[labels_csv], workspace=folder / "workspace")
            result = evaluate_model(model, spec, test_ids, folder=args.model)
            _print_row(name, result)
        # The same recordings seen through a smaller view, with the roadmap drawn four ways.
        cropped = folder / "cropped"
        write_view(
            args.data,
            cropped,
            {rec.recording_id: JunctionGeometry.of(drawn[rec.location_id]).centre_m for rec in recordings},
            VIEW_RADIUS_M,
        )
        cropped_recordings = [load_recording(cropped, recording_id) for recording_id in test_ids]
        cropped_labels = _labels_csv(cropped_recordings, drawn, folder / "cropped_labels.csv")
        cropped_cases = [
            name
            for name in ("as drawn (the baseline)", "every polygon 0.3 m off", "one polygon per arm, both directions", FROM_MAP)
            if name in cases
        ]
        for number, name in enumerate(cropped_cases):
            paths = _saved(cases[name], folder / f"cropped{number}")
            spec = DataSpec(cropped, roadmaps=paths, labels_csvs=[cropped_labels], workspace=folder / f"workspace-cropped{number}")
            _print_row(
                f"{CROPPED}, {name.split(' (')[0].replace('started from the', 'from the')}",
                evaluate_model(model, spec, test_ids, folder=args.model),
            )
        if args.data.resolve() == SAMPLE_DATA_DIR.resolve():
            # Not a drawing but the drivers: the same recordings generated again (same vehicles,
            # routes and speeds), with half or none of them moving over within the lane before a turn.
            for name, slug, drivers in ((HALF_MOVED, "half", {"turn_move_share": 0.5}), (UNMOVED, "unmoved", {"turn_bias_scale": 0.0})):
                regenerated = folder / slug
                generate_sample(regenerated, **drivers)
                spec = DataSpec(regenerated, label_source="auto", workspace=folder / f"workspace-{slug}")
                _print_row(name, evaluate_model(model, spec, test_ids, folder=args.model))


def _labels_csv(recordings: list, roadmaps: dict[int, Roadmap], path: Path) -> Path:
    """The recordings' labels from their location's roadmap as drawn, written to ``path``."""
    write_labels_csv(pd.concat([label_recording(rec, roadmaps[rec.location_id]).labels for rec in recordings]), path)
    return path


def _saved(roadmaps: dict[int, Roadmap], folder: Path) -> list[Path]:
    """Each location's roadmap saved under its usual name in ``folder``."""
    folder.mkdir()
    paths = [folder / roadmap_filename(location) for location in roadmaps]
    for path, roadmap in zip(paths, roadmaps.values(), strict=True):
        roadmap.save(path)
    return paths


def _print_row(name: str, result: dict) -> None:
    test, trees = result["test"], result.get("baselines", {}).get("trees_inputs", {})
    near = accuracy_within(test["earliness"], NEAR_EVENT_S)
    trees_near = accuracy_within(trees.get("earliness", []), NEAR_EVENT_S) if trees else None
    print(
        f"{name:66s} {test['accuracy']:7.3f} {trees.get('accuracy', float('nan')):7.3f}   {'':10s}{near or float('nan'):7.3f} {trees_near or float('nan'):7.3f}",
        flush=True,
    )


if __name__ == "__main__":
    main()
