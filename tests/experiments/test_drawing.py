"""The same junction's roadmap drawn another way (#28's bench_drawing)."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest
import shapely

from intent_core.data import load_recording
from intent_core.experiments.drawing import arm_of, cut_back, moved, one_polygon_per_arm, write_view
from intent_core.labelling import label_recording
from intent_core.model.junction import JunctionGeometry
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


def test_a_smaller_view_keeps_the_rows_inside_it_and_a_track_that_leaves_and_comes_back_goes(small_dataset_dir, tmp_path) -> None:
    centre = JunctionGeometry.of(CROSSING_101.roadmap()).centre_m
    tracks = pd.read_csv(small_dataset_dir / "07_tracks.csv")
    distance = np.hypot(tracks["xCenter"] - centre[0], tracks["yCenter"] - centre[1])
    # One track made to leave the view and come back: a middle stretch of its rows moved far out.
    inside_rows = tracks[distance <= 28.0]
    wanderer = int(inside_rows.groupby("trackId").size().idxmax())
    rows = inside_rows.index[inside_rows["trackId"] == wanderer]
    source = tmp_path / "source"
    source.mkdir()
    for path in [*small_dataset_dir.glob("07_*"), small_dataset_dir / "location_101.roadmap.json"]:
        shutil.copy(path, source / path.name)
    tracks.loc[rows[len(rows) // 3 : 2 * len(rows) // 3], "xCenter"] += 500.0
    tracks.to_csv(source / "07_tracks.csv", index=False)

    write_view(source, tmp_path / "view", {7: centre}, 28.0)
    seen = load_recording(tmp_path / "view", 7, use_cache=False)  # the loader's checks pass
    kept = tracks[np.hypot(tracks["xCenter"] - centre[0], tracks["yCenter"] - centre[1]) <= 28.0]
    kept = kept[kept["trackId"] != wanderer]
    assert wanderer not in set(seen.tracks["trackId"]) and len(seen.tracks) == len(kept) > 1000
    np.testing.assert_array_equal(seen.tracks["frame"].to_numpy(), kept["frame"].to_numpy())
    np.testing.assert_allclose(seen.tracks["xCenter"].to_numpy(), kept["xCenter"].to_numpy())
    meta = seen.tracks_meta.set_index("trackId")
    spans = kept.groupby("trackId")["frame"].agg(["min", "max"])
    assert (meta.loc[spans.index, "initialFrame"] == spans["min"]).all() and (meta.loc[spans.index, "finalFrame"] == spans["max"]).all()
    assert (tmp_path / "view" / "location_101.roadmap.json").is_file() and (tmp_path / "view" / "07_background.png").is_file()


def test_cut_back_ends_every_polygon_at_the_junctions_edge_and_keeps_the_rest() -> None:
    roadmap = CROSSING_101.roadmap()
    centre = JunctionGeometry.of(roadmap).centre_m
    cut = cut_back(roadmap, centre, 11.0)
    assert cut.road_ids == roadmap.road_ids
    circle = shapely.Point(*centre).buffer(11.0)
    for before, after in zip(roadmap.roads, cut.roads, strict=True):
        assert after.heading == before.heading
        assert after.shape.intersection(circle).area < 0.01, "nothing left inside the edge"
        assert after.shape.area == pytest.approx(before.shape.difference(circle).area, rel=0.01)
        assert before.shape.intersection(circle).area > 10.0, "the generator's polygons reach into the box"
