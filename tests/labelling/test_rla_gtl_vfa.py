"""RLA, GTL and VFA on tiny hand-made roadmaps and tracks with known answers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from intent_core.labelling import exclusion_reasons, ground_truth, label_roads
from intent_core.labelling.gtl import NO_EVENT_FRAME
from intent_core.labelling.rla import NO_UNIQUE_ROAD
from intent_core.roadmap import Roadmap


def _box(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def _roadmap(transitions: list[dict] | None = None) -> Roadmap:
    """A plus-shaped toy junction: W_in drives east (heading 0), N_out north (90), E_out east, S_out south."""
    return Roadmap.from_dict(
        {
            "format": "intent-roadmap/1",
            "locationId": 1,
            "roads": [
                {"id": "W_in", "polygon": _box(-50, -2, 2, 2), "heading": [330, 30]},
                {"id": "E_out", "polygon": _box(-2, -2, 50, 2), "heading": [330, 30]},
                {"id": "N_out", "polygon": _box(-2, -2, 2, 50), "heading": [60, 120]},
                {"id": "S_out", "polygon": _box(-2, -50, 2, 2), "heading": [240, 300]},
            ],
            "transitions": transitions or [],
        }
    )


def _tracks(rows: list[tuple[int, int, float, float, float]]) -> pd.DataFrame:
    frame = pd.DataFrame(rows, columns=["trackId", "frame", "xCenter", "yCenter", "heading"])
    return frame.sort_values(["trackId", "frame"]).reset_index(drop=True)


def test_rla_labels_single_overlap_and_unknown_in_roadmap_order() -> None:
    tracks = _tracks(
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
    labels = label_roads(tracks, _roadmap())
    assert labels.road.tolist() == ["W_in", "W_in|E_out", "E_out", "unknown", "N_out", "unknown", "N_out"]
    assert labels.unique_road.tolist() == [0, NO_UNIQUE_ROAD, 1, NO_UNIQUE_ROAD, 2, NO_UNIQUE_ROAD, 2]


def test_rla_handles_more_roads_than_a_bitmask_holds() -> None:
    roads = [{"id": f"r{i}", "polygon": _box(i, 0, i + 1.5, 1), "heading": [0, 360]} for i in range(70)]
    roadmap = Roadmap.from_dict({"format": "intent-roadmap/1", "locationId": 1, "roads": roads})
    tracks = _tracks([(0, 0, 0.5, 0.5, 0.0), (0, 1, 1.2, 0.5, 0.0), (0, 2, 69.2, 0.5, 0.0)])
    assert label_roads(tracks, roadmap).road.tolist() == ["r0", "r0|r1", "r68|r69"]


def test_rla_on_empty_tracks_and_empty_roadmap() -> None:
    empty = _tracks([])
    assert len(label_roads(empty, _roadmap()).road) == 0
    no_roads = Roadmap.from_dict({"format": "intent-roadmap/1", "locationId": 1, "roads": []})
    assert label_roads(_tracks([(0, 0, 1.0, 1.0, 0.0)]), no_roads).road.tolist() == ["unknown"]


def _drive(track_id: int, points: list[tuple[float, float, float]], first_frame: int = 0) -> list[tuple[int, int, float, float, float]]:
    return [(track_id, first_frame + i, x, y, h) for i, (x, y, h) in enumerate(points)]


def test_gtl_entry_exit_event_and_maneuver() -> None:
    straight = [(-30, 0, 0)] * 5 + [(0, 0, 0)] * 3 + [(20, 0, 0)] * 4  # W_in, overlap, E_out
    left = [(-30, 0, 0)] * 4 + [(0.5, 0.5, 45)] * 2 + [(0, 20, 90)] * 3  # W_in, unknown, N_out
    flicker = [(-30, 0, 0)] * 3 + [(0, 20, 90)] * 2 + [(0, 20, 150)] + [(0, 30, 90)] * 3  # flicker to unknown on the exit
    back_and_forth = [(0, 20, 90)] * 2 + [(-30, 0, 0)] * 2 + [(0, 20, 90)] * 2  # N_out, W_in, N_out again
    never = [(100, 100, 0)] * 3
    stays = [(-30, 0, 0)] * 4
    tracks = _tracks(
        _drive(1, straight, 10) + _drive(2, left) + _drive(3, flicker) + _drive(4, back_and_forth) + _drive(5, never) + _drive(6, stays)
    )
    roadmap = _roadmap()
    gtl = ground_truth(tracks, label_roads(tracks, roadmap), roadmap, track_ids=np.array([1, 2, 3, 4, 5, 6, 7])).set_index("trackId")
    assert gtl.loc[1].tolist() == ["W_in", "E_out", "straight", 18]
    assert gtl.loc[2].tolist() == ["W_in", "N_out", "left", 6]
    assert gtl.loc[3].tolist() == ["W_in", "N_out", "left", 3], "an unknown flicker does not break the exit stretch"
    assert gtl.loc[4].tolist() == ["N_out", "N_out", "unknown", NO_EVENT_FRAME], "exit == entry"
    assert gtl.loc[5].tolist() == ["", "", "unknown", NO_EVENT_FRAME], "never on a unique road"
    assert gtl.loc[6].tolist() == ["W_in", "W_in", "unknown", NO_EVENT_FRAME]
    assert gtl.loc[7].tolist() == ["", "", "unknown", NO_EVENT_FRAME], "a track without rows"


def test_gtl_applies_transition_overrides() -> None:
    tracks = _tracks(_drive(1, [(-30, 0, 0)] * 3 + [(0, -20, 270)] * 3))
    plain = _roadmap()
    assert ground_truth(tracks, label_roads(tracks, plain), plain)["maneuver"].tolist() == ["right"]
    overridden = _roadmap([{"from": "W_in", "to": "S_out", "maneuver": "u_turn"}])
    assert ground_truth(tracks, label_roads(tracks, overridden), overridden)["maneuver"].tolist() == ["u_turn"]


def _kinematic_track(track_id: int, x: np.ndarray, y: np.ndarray, frame_rate_hz: float = 25.0) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "trackId": track_id,
            "frame": np.arange(len(x)),
            "xCenter": x,
            "yCenter": y,
            "heading": 0.0,
            "xVelocity": np.gradient(x) * frame_rate_hz,
            "yVelocity": np.gradient(y) * frame_rate_hz,
        }
    )


def test_vfa_excludes_vrus_and_parked_cars_but_not_a_long_wait() -> None:
    frames = 3000
    t = np.arange(frames)
    rng = np.random.default_rng(0)
    parked_x = 5.0 + 0.03 * np.sin(t / 40.0) + rng.normal(0, 0.002, frames)
    # Drive 40 m, wait 30 s at the line, drive 40 m more.
    speed = np.concatenate([np.full(400, 10.0 / 25), np.zeros(750), np.full(400, 10.0 / 25)])
    waiting_x = np.cumsum(speed)
    tracks = pd.concat(
        [
            _kinematic_track(0, parked_x, np.zeros(frames)),
            _kinematic_track(1, waiting_x, np.zeros(len(waiting_x))),
            _kinematic_track(2, np.linspace(0, 30, 900), np.zeros(900)),
            _kinematic_track(3, np.linspace(0, 90, 600), np.zeros(600)),
            _kinematic_track(4, np.full(50, 3.0), np.zeros(50)),
        ]
    )
    meta = pd.DataFrame({"trackId": [0, 1, 2, 3, 4], "class": ["car", "car", "pedestrian", "bicycle", "truck_bus"]})
    reasons = exclusion_reasons(tracks, meta)
    assert reasons.to_dict() == {0: "stationary", 1: "", 2: "pedestrian", 3: "bicycle", 4: "stationary"}


@pytest.mark.parametrize("heading_deg", [0.0, 359.9, 360.0, -0.1, 720.0])
def test_rla_normalises_headings(heading_deg: float) -> None:
    tracks = _tracks([(0, 0, -20.0, 0.0, heading_deg)])
    assert label_roads(tracks, _roadmap()).road.tolist() == ["W_in"]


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
