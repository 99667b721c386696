"""RLA: which road each row lies on, the reference and its exact fast version."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from intent_core.labelling import label_roads
from intent_core.labelling.rla import NO_UNIQUE_ROAD
from intent_core.roadmap import Roadmap
from tests.fakes.plus_junction import box, plus_roadmap, tracks_of


def test_rla_labels_single_overlap_and_unknown_in_roadmap_order() -> None:
    tracks = tracks_of(
        [
            (0, 0, -20.0, 0.0, 5.0),  # W_in only (E_out polygon does not reach x = -20)
            (0, 1, 0.0, 0.0, 355.0),  # inside W_in and E_out, heading fits both: overlap, roadmap order
            (0, 2, 20.0, 0.0, 10.0),  # E_out
            (0, 3, 20.0, 0.0, 180.0),  # right place, wrong direction: unknown
            (0, 4, 0.0, 20.0, 90.0),  # N_out
            (0, 5, 100.0, 100.0, 0.0),  # nowhere
            (0, 6, 0.0, 0.0, 90.0),  # centre, heading north: only N_out's range
        ]
    )
    labels = label_roads(tracks, plus_roadmap())
    assert labels.road.tolist() == ["W_in", "W_in|E_out", "E_out", "unknown", "N_out", "unknown", "N_out"]
    assert labels.unique_road.tolist() == [0, NO_UNIQUE_ROAD, 1, NO_UNIQUE_ROAD, 2, NO_UNIQUE_ROAD, 2]


def test_rla_handles_more_roads_than_a_bitmask_holds() -> None:
    roads = [{"id": f"r{i}", "polygon": box(i, 0, i + 1.5, 1), "heading": [0, 360]} for i in range(70)]
    roadmap = Roadmap.from_dict({"format": "intent-roadmap/1", "locationId": 1, "roads": roads})
    tracks = tracks_of([(0, 0, 0.5, 0.5, 0.0), (0, 1, 1.2, 0.5, 0.0), (0, 2, 69.2, 0.5, 0.0)])
    assert label_roads(tracks, roadmap).road.tolist() == ["r0", "r0|r1", "r68|r69"]


def test_rla_on_empty_tracks_and_empty_roadmap() -> None:
    empty = tracks_of([])
    assert len(label_roads(empty, plus_roadmap()).road) == 0
    no_roads = Roadmap.from_dict({"format": "intent-roadmap/1", "locationId": 1, "roads": []})
    assert label_roads(tracks_of([(0, 0, 1.0, 1.0, 0.0)]), no_roads).road.tolist() == ["unknown"]


@pytest.mark.parametrize("heading_deg", [0.0, 359.9, 360.0, -0.1, 720.0])
def test_rla_normalises_headings(heading_deg: float) -> None:
    tracks = tracks_of([(0, 0, -20.0, 0.0, heading_deg)])
    assert label_roads(tracks, plus_roadmap()).road.tolist() == ["W_in"]


def test_fast_rla_equals_the_reference_everywhere(sample_dir) -> None:
    """The lookup-table path gives exactly the reference result, on edges and bounds included."""
    from intent_core.labelling.rla import label_roads_reference
    from intent_core.roadmap import roadmap_filename

    roadmap = Roadmap.load(sample_dir / roadmap_filename(101))
    rng = np.random.default_rng(11)
    count = 200_000
    x = rng.uniform(-5, 140, count)
    y = rng.uniform(-95, 5, count)
    heading = rng.uniform(-20, 380, count)
    # Points exactly on polygon vertices and edges, and headings exactly on the range bounds.
    vertices = np.array([point for road in roadmap.roads for point in road.polygon])
    edge_t = rng.uniform(0, 1, len(vertices))
    following = np.roll(vertices, -1, axis=0)
    on_edges = vertices + edge_t[:, None] * (following - vertices)
    bounds = np.array([bound for road in roadmap.roads for bound in road.heading.to_list()])
    extra_xy = np.concatenate([vertices, on_edges])
    x = np.concatenate([x, extra_xy[:, 0], np.repeat(extra_xy[:, 0], 2)])
    y = np.concatenate([y, extra_xy[:, 1], np.repeat(extra_xy[:, 1], 2)])
    heading = np.concatenate([heading, rng.choice(bounds, len(extra_xy)), rng.choice(bounds, 2 * len(extra_xy))])
    tracks = pd.DataFrame({"xCenter": x, "yCenter": y, "heading": heading})
    fast, reference = label_roads(tracks, roadmap), label_roads_reference(tracks, roadmap)
    assert (fast.road.astype(str).to_numpy() == reference.road.astype(str).to_numpy()).all()
    np.testing.assert_array_equal(fast.unique_road, reference.unique_road)
    assert (fast.road.astype(str) != "unknown").mean() > 0.02
    # A road open to every heading (the junction's middle, say), over the others.
    data = roadmap.to_dict()
    data["roads"].append({"id": "middle", "polygon": [[40, -60], [90, -60], [90, -20], [40, -20]], "heading": [0, 360]})
    with_middle = Roadmap.from_dict(data)
    fast, reference = label_roads(tracks, with_middle), label_roads_reference(tracks, with_middle)
    assert (fast.road.astype(str).to_numpy() == reference.road.astype(str).to_numpy()).all()
    assert (fast.road.astype(str) == "middle").sum() > 1000
