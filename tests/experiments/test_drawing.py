"""The same junction's roadmap drawn another way (#28's bench_drawing)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import shapely

from intent_core.data import load_recording
from intent_core.experiments.drawing import arm_of, moved, one_polygon_per_arm
from intent_core.labelling import label_recording
from intent_core.sample.geometry import CROSSING_101


def test_moved_shifts_every_polygon_and_keeps_the_rest() -> None:
    roadmap = CROSSING_101.roadmap()
    shifted = moved(roadmap, (0.3, -1.0))
    assert shifted.road_ids == roadmap.road_ids and shifted.location_id == roadmap.location_id
    for before, after in zip(roadmap.roads, shifted.roads, strict=True):
        np.testing.assert_allclose(np.asarray(after.polygon) - np.asarray(before.polygon), np.tile([0.3, -1.0], (len(before.polygon), 1)))
        assert after.heading == before.heading


def test_one_polygon_per_arm_puts_both_directions_on_one_hull_and_labels_the_same(small_dataset_dir) -> None:
    roadmap = CROSSING_101.roadmap()
    merged = one_polygon_per_arm(roadmap)
    assert arm_of("N_in") == arm_of("N_out") == "N"
    for road in roadmap.roads:
        hull = merged.road(road.id).shape
        assert hull.equals(merged.road(f"{arm_of(road.id)}_in").shape)
        assert hull.buffer(1e-6).contains(road.shape), "the hull holds the road as drawn"
        assert merged.road(road.id).heading == road.heading
    # Each arm's hull is about both directions' area: they are side by side, not on top of each other.
    north = shapely.union_all([roadmap.road("N_in").shape, roadmap.road("N_out").shape])
    assert merged.road("N_in").shape.area >= 0.99 * north.area
    recording = load_recording(small_dataset_dir, 7)
    pd.testing.assert_frame_equal(label_recording(recording, merged).labels, label_recording(recording, roadmap).labels)
