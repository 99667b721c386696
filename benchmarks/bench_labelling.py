"""Labelling speed on a 1M-row recording: RLA and the whole label step, against a per-row loop.

Run: ``.venv/bin/python -m benchmarks.bench_labelling [--rows N]``. Targets (2 cores): RLA at least
3M rows/s, and at least 50x a plain per-row Python loop of the same rule.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks._tiled import tiled_recording
from intent_core.constants import ROAD_OVERLAP_SEPARATOR, ROAD_UNKNOWN
from intent_core.labelling import label_recording, label_roads
from intent_core.labelling.rla import CompiledRoadmap
from intent_core.roadmap import Roadmap, roadmap_filename
from intent_core.workspace import SAMPLE_DATA_DIR


def _point_in_polygon(x: float, y: float, polygon: tuple[tuple[float, float], ...]) -> bool:
    inside = False
    count = len(polygon)
    for i in range(count):
        x1, y1 = polygon[i]
        x2, y2 = polygon[(i + 1) % count]
        if (y1 > y) != (y2 > y) and x < (x2 - x1) * (y - y1) / (y2 - y1) + x1:
            inside = not inside
    return inside


def _heading_in(heading: float, lo: float, hi: float) -> bool:
    heading %= 360.0
    return lo <= heading <= hi if lo <= hi else heading >= lo or heading <= hi


def loop_labels(x: np.ndarray, y: np.ndarray, heading: np.ndarray, roadmap: Roadmap) -> list[str]:
    """The baseline: the same rule, one row and one road at a time in plain Python."""
    labels = []
    for xi, yi, hi in zip(x.tolist(), y.tolist(), heading.tolist(), strict=True):
        hits = [
            road.id
            for road in roadmap.roads
            if _heading_in(hi, road.heading.lo_deg, road.heading.hi_deg) and _point_in_polygon(xi, yi, road.polygon)
        ]
        labels.append(ROAD_OVERLAP_SEPARATOR.join(hits) or ROAD_UNKNOWN)
    return labels


def best_of(repeats: int, function) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        times.append(time.perf_counter() - started)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rows", type=int, default=1_000_000)
    parser.add_argument("--loop-rows", type=int, default=50_000, help="rows timed for the per-row loop")
    args = parser.parse_args()

    recording = tiled_recording(args.rows)
    roadmap = Roadmap.load(SAMPLE_DATA_DIR / roadmap_filename(recording.location_id))
    rows = len(recording.tracks)
    print(f"recording: {rows:,} rows, {len(recording.tracks_meta):,} tracks, {len(roadmap.roads)} roads")

    compile_s = best_of(3, lambda: CompiledRoadmap(roadmap))
    rla_s = best_of(3, lambda: label_roads(recording.tracks, roadmap))
    label_s = best_of(3, lambda: label_recording(recording, roadmap))
    subset = recording.tracks.iloc[: args.loop_rows]
    started = time.perf_counter()
    looped = loop_labels(subset["xCenter"].to_numpy(), subset["yCenter"].to_numpy(), subset["heading"].to_numpy(), roadmap)
    loop_s = time.perf_counter() - started
    vectorised = label_roads(subset, roadmap).road.astype(str).tolist()
    agreement = np.mean(np.array(looped) == np.array(vectorised))

    rla_rate, label_rate, loop_rate = rows / rla_s, rows / label_s, len(subset) / loop_s
    print(f"roadmap lookup tables:   {compile_s * 1000:8.1f} ms  (built once per roadmap, then cached)")
    print(f"RLA (vectorised):        {rla_s * 1000:8.1f} ms  {rla_rate / 1e6:6.2f} M rows/s   (target >= 3 M rows/s)")
    print(f"whole label step:        {label_s * 1000:8.1f} ms  {label_rate / 1e6:6.2f} M rows/s")
    print(f"per-row Python loop:     {loop_rate / 1e3:8.1f} k rows/s  (timed on {len(subset):,} rows)")
    print(f"RLA speed-up vs loop:    {rla_rate / loop_rate:8.0f}x      (target >= 50x)")
    print(f"label step vs loop RLA:  {label_rate / loop_rate:8.0f}x")
    print(f"loop and vectorised labels agree on {agreement:.2%} of the timed rows")


if __name__ == "__main__":
    main()
