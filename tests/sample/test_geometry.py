"""The generated locations' road geometry: roundabouts (#28's generated layouts)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from intent_core.sample.geometry import RING_BEND_DEG, ROUNDABOUT_106, ROUNDABOUT_107, Arm, Location, vehicle_path

ROUNDABOUTS = (ROUNDABOUT_106, ROUNDABOUT_107)


def _polar_deg(location: Location, points_m: np.ndarray) -> np.ndarray:
    offset = points_m - location.center
    return np.degrees(np.arctan2(offset[:, 1], offset[:, 0])) % 360.0


@pytest.mark.parametrize("location", ROUNDABOUTS, ids=lambda loc: str(loc.location_id))
def test_every_route_circulates_counter_clockwise_on_the_ring_and_never_crosses_the_island(location: Location) -> None:
    island_m = location.ring_radius_m - location.lane_width_m / 2
    for entry, exit_ in location.routes():
        path = vehicle_path(location, entry, exit_)
        radius_m = np.linalg.norm(path.points_m - location.center, axis=1)
        on_ring = (path.arc_m >= path.ring_join_m) & (path.arc_m <= path.ring_leave_m)
        assert np.abs(radius_m[on_ring] - location.ring_radius_m).max() < 1e-6
        assert radius_m.min() > island_m, f"{entry.name}->{exit_.name} drives over the central island"
        # Counter-clockwise: the polar angle grows along the ring, and the heading is 90 degrees past it.
        polar = np.unwrap(np.radians(_polar_deg(location, path.points_m[on_ring])))
        assert (np.diff(polar) > 0).all()
        heading_minus_polar = np.degrees(path.heading_rad[on_ring][1:-1] - polar[1:-1])
        assert np.abs((heading_minus_polar - 90.0 + 180.0) % 360.0 - 180.0).max() < 1.0
        # Into the junction on the entry arm's inbound lane, out on the exit arm's outbound lane.
        first, last = path.points_m[0], path.points_m[-1]
        assert np.linalg.norm(first - location.lane_point(entry, location.arm_length_m(entry), True)) < 1e-6
        assert np.linalg.norm(last - location.lane_point(exit_, location.arm_length_m(exit_), False)) < 1e-6


@pytest.mark.parametrize("location", ROUNDABOUTS, ids=lambda loc: str(loc.location_id))
def test_a_right_turn_takes_the_first_exit_and_a_left_turn_the_last(location: Location) -> None:
    """Right-hand traffic round a counter-clockwise ring: the exits in order round it are right,
    (straight,) left, so each maneuver covers more of the ring than the one before."""
    ring_m: dict[str, list[float]] = {}
    for entry, exit_ in location.routes():
        path = vehicle_path(location, entry, exit_)
        # From the arms' angles alone: counter-clockwise from the entry arm to the exit arm.
        between_arms_deg = (exit_.angle_deg - entry.angle_deg) % 360.0
        joins, leaves = _polar_deg(location, path.at(np.array([path.ring_join_m, path.ring_leave_m]))[0])
        assert (leaves - joins) % 360.0 == pytest.approx(between_arms_deg - 2 * RING_BEND_DEG, abs=0.01)
        ring_m.setdefault(location.true_maneuver(entry, exit_), []).append(path.ring_leave_m - path.ring_join_m)
    order = [m for m in ("right", "straight", "left") if m in ring_m]
    assert order[0] == "right" and order[-1] == "left"
    for shorter, longer in itertools.pairwise(order):
        assert max(ring_m[shorter]) < min(ring_m[longer])


@pytest.mark.parametrize("location", ROUNDABOUTS, ids=lambda loc: str(loc.location_id))
def test_the_ring_coordinate_is_the_same_place_for_every_route(location: Location) -> None:
    """Vehicles of every route share one coordinate while circulating, so they can follow each other."""
    for entry, exit_ in location.routes():
        path = vehicle_path(location, entry, exit_)
        arc = np.linspace(path.ring_join_m, path.ring_leave_m, 20)
        expected_m = np.radians(_polar_deg(location, path.at(arc)[0])) * location.ring_radius_m
        got_m = path.ring_coordinate_m(arc)
        wrapped = (got_m - expected_m + path.ring_length_m / 2) % path.ring_length_m - path.ring_length_m / 2
        assert np.abs(wrapped).max() < 0.01
        assert path.ring_length_m == pytest.approx(2 * math.pi * location.ring_radius_m)


@pytest.mark.parametrize("location", ROUNDABOUTS, ids=lambda loc: str(loc.location_id))
def test_a_roundabouts_roads_end_outside_the_ring(location: Location) -> None:
    ring_edge_m = location.ring_radius_m + location.lane_width_m / 2
    roadmap = location.roadmap()
    assert len(roadmap.roads) == 2 * len(location.arms)
    for road in roadmap.roads:
        nearest_m = min(math.dist(point, location.center) for point in road.polygon)
        assert nearest_m > ring_edge_m, f"{road.id} reaches onto the ring ({nearest_m:.1f} m from the centre)"


def test_a_roundabout_whose_arms_end_on_its_ring_is_refused() -> None:
    with pytest.raises(ValueError, match="must end outside the ring"):
        Location(
            106,
            "bad",
            arms=(Arm("A", 0.0), Arm("B", 120.0)),
            view_width_m=100,
            view_height_m=80,
            junction_radius_m=15.0,
            ring_radius_m=14.0,
        )
