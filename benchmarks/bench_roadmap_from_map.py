"""How well roadmaps made from lanelet2 maps label, against the hand-drawn (shipped) roadmaps.

For the bundled sample and a generated INTERACTION folder, and for several heading margins, it
prints, over the moving vehicles that cross a junction (the generator's truth):

- agreement: the share whose maneuver equals the one the hand-drawn roadmap gives;
- truth: the share whose maneuver is the true one (the hand-drawn roadmap's share beside it);
- unknown rows: the share of moving vehicles' rows on no road (lower is better for review);
- agree all: the agreement over every moving vehicle, those the recording's start or end cuts
  off inside the junction included (the hand-drawn regions reach into the box, these do not);
- event +s: the median delay of the event frame (the first frame on the exit road) where both
  agree: the map's exit regions start where the junction ends;
- the time to make the roadmap from the map.

Then, for each generated map of a way real maps went wrong (``intent_core.sample.junction_maps``:
a ring whose links kink, a T down a roundabout's arm, curved arms, turn bays with a lane add and a
driveway, tracks cut inside the ring), with the junction chosen by the traffic and by the map
alone: the agreement with the generator's truth over the decided tracks, the share of tracks with
a true maneuver left unknown, the share of moving rows on no road, and the time to make the
roadmap.

Run: ``.venv/bin/python -m benchmarks.bench_roadmap_from_map``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import pandas as pd

from intent_core.data import find_recordings, get_adapter, load_source
from intent_core.labelling import label_recording
from intent_core.labelling.coverage import coverage
from intent_core.maps.from_map import roadmap_from_map
from intent_core.maps.lanelet_map import load_lanelet_map
from intent_core.roadmap import Roadmap
from intent_core.sample import load_truth
from intent_core.sample.formats import generate_interaction_sample, load_interaction_truth
from intent_core.sample.junction_maps import PROJECTION, SCENARIOS, scenario_recording, score_labels
from intent_core.workspace import SAMPLE_DATA_DIR, Workspace

MARGINS_DEG = (10.0, 20.0, 30.0, 45.0)


def _rows(folder: Path, dataset: str, truth_of, workspace: Workspace, margin_deg: float) -> tuple[pd.DataFrame, float, float, float]:
    adapter = get_adapter(dataset)
    tables, unknown_map, unknown_hand, seconds = [], [], [], 0.0
    for source in find_recordings(folder, dataset):
        recording = load_source(source, workspace)
        started = time.perf_counter()
        from_map = roadmap_from_map(adapter.load_map(folder, recording.location_id), recording.location_id, heading_margin_deg=margin_deg)
        seconds += time.perf_counter() - started
        hand = Roadmap.load(folder / f"location_{recording.location_id}.roadmap.json")
        by_map, by_hand = label_recording(recording, from_map), label_recording(recording, hand)
        unknown_map.append(coverage(by_map).unknown_row_share)
        unknown_hand.append(coverage(by_hand).unknown_row_share)
        merged = by_map.labels.merge(by_hand.labels, on="trackId", suffixes=("_map", "_hand")).merge(truth_of(source), on="trackId")
        merged["event_shift_s"] = (merged["eventFrame_map"] - merged["eventFrame_hand"]) / recording.meta.frame_rate_hz
        tables.append(merged[(merged["excluded_map"] == "") & (merged["parked"] == 0)])
    return pd.concat(tables), sum(unknown_map) / len(unknown_map), sum(unknown_hand) / len(unknown_hand), seconds


def generated_maps(scratch: Path) -> None:
    """Print agreement and unknown share per generated map."""
    print(
        f"\n{'generated map':20} {'junction by':>11} {'tracks':>7} {'decided':>8} {'agreement':>10} {'unknown':>8} {'no road':>8} {'make s':>7}"
    )
    for name, build in SCENARIOS.items():
        scenario = build()
        lanelet_map = load_lanelet_map(scenario.write(scratch / f"{name}.osm"), PROJECTION)
        recording, truth = scenario_recording(scenario)
        for rule, traffic in (("traffic", recording.tracks[["xCenter", "yCenter"]].to_numpy()), ("map", None)):
            started = time.perf_counter()
            roadmap = roadmap_from_map(lanelet_map, recording.location_id, traffic_xy=traffic)
            seconds = time.perf_counter() - started
            result = label_recording(recording, roadmap)
            outcome = score_labels(result.labels, truth)
            print(
                f"{name:20} {rule:>11} {len(truth):>7} {outcome.decided:>8} {outcome.agreement:>10.3f} {outcome.unknown_share:>8.3f} "
                f"{coverage(result).unknown_row_share:>8.3f} {seconds:>7.2f}"
            )


def main() -> None:
    """Print the table for both folders, then the generated maps'."""
    with tempfile.TemporaryDirectory() as scratch:
        interaction = Path(scratch) / "interaction"
        generate_interaction_sample(interaction, duration_s=150.0, recordings_per_location=3)
        cases = (
            ("bundled sample (inD layout)", SAMPLE_DATA_DIR, "ind", lambda s: load_truth(SAMPLE_DATA_DIR, s.recording_id)),
            ("INTERACTION layout", interaction, "interaction", lambda s: load_interaction_truth(interaction, s.key)),
        )
        print(
            f"{'data':28} {'margin':>7} {'vehicles':>9} {'agreement':>10} {'truth map':>10} {'truth hand':>11} {'unknown map':>12} "
            f"{'unknown hand':>13} {'moving':>7} {'agree all':>10} {'event +s':>9} {'make s':>7}"
        )
        for name, folder, dataset, truth_of in cases:
            workspace = Workspace(Path(scratch) / "ws")
            for margin in MARGINS_DEG:
                moving, unknown_map, unknown_hand, seconds = _rows(folder, dataset, truth_of, workspace, margin)
                rows = moving[moving["crossesJunction"] == 1]
                agreement = (rows["maneuver_map"] == rows["maneuver_hand"]).mean()
                agreement_all = (moving["maneuver_map"] == moving["maneuver_hand"]).mean()
                both = rows[(rows["maneuver_map"] == rows["maneuver_hand"]) & rows["event_shift_s"].notna()]
                shift_s = both["event_shift_s"].median()
                truth_map = (rows["maneuver_map"] == rows["maneuver"]).mean()
                truth_hand = (rows["maneuver_hand"] == rows["maneuver"]).mean()
                print(
                    f"{name:28} {margin:>6.0f}° {len(rows):>9} {agreement:>10.3f} {truth_map:>10.3f} {truth_hand:>11.3f} "
                    f"{unknown_map:>12.3f} {unknown_hand:>13.3f} {len(moving):>7} {agreement_all:>10.3f} {shift_s:>9.2f} {seconds:>7.2f}"
                )
        generated_maps(Path(scratch))


if __name__ == "__main__":
    main()
