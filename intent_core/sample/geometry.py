"""Road geometry of the generated sample locations.

A location is a junction centre plus arms. Each arm carries one lane per direction, right-hand
traffic: the inbound lane (towards the centre) lies on the arm's left-normal side, the outbound lane
on its right-normal side. Vehicle paths are the inbound lane, a cubic Bezier through the junction
that approximates a circular arc (so right turns are tight and left turns wide), and the outbound
lane. At a roundabout (``ring_radius_m``) the path between the lanes is a curve onto the ring, the
ring counter-clockwise to the exit, and a curve off it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Final

import numpy as np

from intent_core.data.ind import IND_BACKGROUND_SCALE_DOWN
from intent_core.errors import IntentError
from intent_core.roadmap import HeadingRange, Road, Roadmap, maneuver_from_turn, wrap_deg_signed

PATH_SAMPLE_SPACING_M: Final[float] = 0.25
ROADMAP_HEADING_HALF_WIDTH_DEG: Final[float] = 35.0
"""Half width of each lane's heading range in the shipped roadmaps: lane wander stays well inside."""
ROADMAP_LANE_MARGIN_M: Final[float] = 0.6
"""How far a lane polygon reaches past the lane's outer edge and over the centre line."""
ROADMAP_JUNCTION_OVERRUN_M: Final[float] = 2.0
"""Lane polygons reach this far past the junction centre, so opposite roads overlap there."""
RING_BEND_DEG: Final[float] = 32.0
"""A roundabout's entry joins the ring this far (counter-clockwise) past its arm, an exit leaves this far before."""
ROADMAP_RING_CLEARANCE_M: Final[float] = 1.0
"""At a roundabout the lane polygons end this far outside the ring lane's outer edge, so that no
circulating vehicle is on an arm's road."""


def unit(angle_deg: float) -> np.ndarray:
    """The unit vector (2,) at ``angle_deg`` (counter-clockwise from +x)."""
    rad = math.radians(angle_deg)
    return np.array([math.cos(rad), math.sin(rad)])


def left_normal(direction: np.ndarray) -> np.ndarray:
    """``direction`` (2,) turned 90 degrees to the left."""
    return np.array([-direction[1], direction[0]])


@dataclass(frozen=True)
class Arm:
    """One arm of a junction. ``angle_deg`` points from the centre outwards."""

    name: str
    angle_deg: float
    minor: bool = False
    """Vehicles arriving on a minor arm usually stop at the line to yield."""


@dataclass(frozen=True)
class Location:
    """A generated junction, in dataset metres (x right, y up, y negative inside the view)."""

    location_id: int
    name: str
    arms: tuple[Arm, ...]
    view_width_m: float
    view_height_m: float
    center_offset_m: tuple[float, float] = (0.0, 0.0)
    lane_width_m: float = 3.5
    junction_radius_m: float = 11.0
    """Distance from the centre to where the lanes end and the paths start to turn."""
    ring_radius_m: float = 0.0
    """0: an intersection. Otherwise a roundabout: the radius of its one ring lane's centre line,
    driven counter-clockwise (right-hand traffic); ``junction_radius_m`` must then reach past the
    ring's outer edge, where the curves onto and off the ring begin."""
    ortho_px_to_meter: float = 0.00814
    speed_limit_mps: float = 50.0 / 3.6
    lat_location: float = 50.78
    lon_location: float = 6.06

    def __post_init__(self) -> None:
        if not self.ring_radius_m:
            return
        if self.junction_radius_m <= self.ring_radius_m + self.lane_width_m:
            raise ValueError(
                f"{self.name}: the arms' lanes must end outside the ring "
                f"(junction_radius_m {self.junction_radius_m} <= ring {self.ring_radius_m} + lane {self.lane_width_m})"
            )
        angles = sorted(arm.angle_deg % 360.0 for arm in self.arms)
        gaps = np.diff([*angles, angles[0] + 360.0])
        if gaps.min() <= 2 * RING_BEND_DEG:
            raise ValueError(
                f"{self.name}: neighbouring arms of a roundabout must lie more than {2 * RING_BEND_DEG:g} degrees apart, found {gaps.min():g}"
            )

    @property
    def is_roundabout(self) -> bool:
        return self.ring_radius_m > 0.0

    @property
    def utm_origin_m(self) -> tuple[float, float]:
        """The recordings' ``xUtmOrigin``/``yUtmOrigin``: where the dataset frame sits in UTM (zone 32)."""
        return 294000.0 + self.location_id, 5628000.0 + self.location_id

    @property
    def crosswalk_m(self) -> float:
        """Distance of each arm's zebra crossing (its centre) from the junction centre."""
        return self.junction_radius_m + 4.0

    @property
    def stop_line_m(self) -> float:
        """Distance of the stop lines from the centre: vehicles wait before the crossing."""
        return self.crosswalk_m + 2.8

    @property
    def background_m_per_px(self) -> float:
        return self.ortho_px_to_meter * IND_BACKGROUND_SCALE_DOWN

    @property
    def center(self) -> np.ndarray:
        return np.array([self.view_width_m / 2 + self.center_offset_m[0], -self.view_height_m / 2 + self.center_offset_m[1]])

    def arm_index(self, name: str) -> int:
        return [arm.name for arm in self.arms].index(name)

    def arm_length_m(self, arm: Arm) -> float:
        """Distance from the centre to the view's border along the arm (lanes run to the edge)."""
        direction = unit(arm.angle_deg)
        cx, cy = self.center
        limits = []
        for component, low, high, origin in (
            (direction[0], 0.0, self.view_width_m, cx),
            (direction[1], -self.view_height_m, 0.0, cy),
        ):
            if abs(component) > 1e-9:
                bound = high if component > 0 else low
                limits.append((bound - origin) / component)
        return float(min(limits))

    def lane_point(self, arm: Arm, distance_m: float | np.ndarray, inbound: bool, lateral_m: float = 0.0) -> np.ndarray:
        """Points on an arm at ``distance_m`` from the centre; ``lateral_m`` is added to the lane centre
        towards the lane's outer edge. Shape (2,) or (N, 2)."""
        direction = unit(arm.angle_deg)
        side = left_normal(direction) * (1.0 if inbound else -1.0)
        distance = np.asarray(distance_m, dtype=float)[..., None]
        return np.asarray(self.center + distance * direction + (self.lane_width_m / 2 + lateral_m) * side)

    def inbound_heading_deg(self, arm: Arm) -> float:
        return (arm.angle_deg + 180.0) % 360.0

    def outbound_heading_deg(self, arm: Arm) -> float:
        return arm.angle_deg % 360.0

    def true_maneuver(self, entry: Arm, exit_: Arm) -> str:
        turn = wrap_deg_signed(self.outbound_heading_deg(exit_) - self.inbound_heading_deg(entry))
        return maneuver_from_turn(float(turn))

    def routes(self) -> list[tuple[Arm, Arm]]:
        """Every (entry, exit) arm pair except u-turns."""
        return [(a, b) for a in self.arms for b in self.arms if a is not b]

    def roadmap(self) -> Roadmap:
        """The shipped roadmap: an inbound and an outbound road per arm."""
        roads = []
        half = ROADMAP_HEADING_HALF_WIDTH_DEG
        for arm in self.arms:
            far = self.arm_length_m(arm) + 3.0
            near = (
                self.ring_radius_m + self.lane_width_m / 2 + ROADMAP_RING_CLEARANCE_M if self.is_roundabout else -ROADMAP_JUNCTION_OVERRUN_M
            )
            for inbound, suffix in ((True, "in"), (False, "out")):
                inner = -self.lane_width_m / 2 - ROADMAP_LANE_MARGIN_M  # just over the centre line
                outer = self.lane_width_m / 2 + ROADMAP_LANE_MARGIN_M
                corners = [
                    self.lane_point(arm, near, inbound, inner),
                    self.lane_point(arm, far, inbound, inner),
                    self.lane_point(arm, far, inbound, outer),
                    self.lane_point(arm, near, inbound, outer),
                ]
                heading = self.inbound_heading_deg(arm) if inbound else self.outbound_heading_deg(arm)
                roads.append(
                    Road(
                        id=f"{arm.name}_{suffix}",
                        polygon=tuple((round(float(x), 3), round(float(y), 3)) for x, y in corners),
                        heading=HeadingRange(round((heading - half) % 360.0, 3), round((heading + half) % 360.0, 3)),
                    )
                )
        return Roadmap(location_id=self.location_id, roads=roads, extra={"name": self.name})


@dataclass(frozen=True)
class Path:
    """A polyline sampled every PATH_SAMPLE_SPACING_M metres, with arc length and heading.

    Shapes: ``points_m`` (K, 2); ``arc_m``, ``heading_rad`` and ``curvature_per_m`` (K,).
    """

    points_m: np.ndarray
    entry_end_m: float
    """Arc length of the stop line (vehicles) or of the kerb before crossing (pedestrians)."""
    exit_start_m: float
    """Arc length where the outbound lane begins."""
    ring_join_m: float = math.nan
    """Arc length where the path joins a roundabout's ring (NaN: no ring)."""
    ring_leave_m: float = math.nan
    """Arc length where it leaves the ring."""
    ring_origin_m: float = math.nan
    """Where it joins, along the ring counter-clockwise from the ring's east point (m), so that
    vehicles of every route share one coordinate while circulating."""
    ring_length_m: float = math.nan
    """The ring's circumference at the path's lateral offset (m)."""

    def ring_coordinate_m(self, arc_m: np.ndarray) -> np.ndarray:
        """Position along the ring (m, counter-clockwise from its east point, modulo its length) at
        arc lengths ``arc_m`` (N,) between joining and leaving it."""
        return np.asarray((self.ring_origin_m + arc_m - self.ring_join_m) % self.ring_length_m)

    @cached_property
    def arc_m(self) -> np.ndarray:
        steps = np.linalg.norm(np.diff(self.points_m, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(steps)])

    @property
    def length_m(self) -> float:
        return float(self.arc_m[-1])

    @cached_property
    def heading_rad(self) -> np.ndarray:
        gradient = np.gradient(self.points_m, axis=0)
        return np.unwrap(np.arctan2(gradient[:, 1], gradient[:, 0]))

    @cached_property
    def curvature_per_m(self) -> np.ndarray:
        return np.asarray(np.gradient(self.heading_rad, self.arc_m))

    def at(self, arc_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position (N, 2), heading (N,) and right normal (N, 2) at arc lengths ``arc_m`` (N,)."""
        x = np.interp(arc_m, self.arc_m, self.points_m[:, 0])
        y = np.interp(arc_m, self.arc_m, self.points_m[:, 1])
        heading = np.interp(arc_m, self.arc_m, self.heading_rad)
        right = np.stack([np.sin(heading), -np.cos(heading)], axis=-1)
        return np.stack([x, y], axis=-1), heading, right


def _segment(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    count = max(2, int(math.ceil(np.linalg.norm(end - start) / PATH_SAMPLE_SPACING_M)) + 1)
    return np.asarray(start + np.linspace(0.0, 1.0, count)[:, None] * (end - start))


def _arc_bezier(start: np.ndarray, start_dir: np.ndarray, end: np.ndarray, end_dir: np.ndarray) -> np.ndarray:
    chord = float(np.linalg.norm(end - start))
    turn = abs(math.atan2(start_dir[0] * end_dir[1] - start_dir[1] * end_dir[0], float(start_dir @ end_dir)))
    # Control distance of a cubic Bezier that best matches a circular arc of this turn angle.
    ratio = (4.0 / 3.0) * math.tan(turn / 4.0) / (2.0 * math.sin(turn / 2.0)) if turn > 1e-3 else 1.0 / 3.0
    control = chord * ratio
    p1, p2 = start + control * start_dir, end - control * end_dir
    t = np.linspace(0.0, 1.0, max(8, int(chord / PATH_SAMPLE_SPACING_M * 1.6)))[:, None]
    return np.asarray((1 - t) ** 3 * start + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t**2 * p2 + t**3 * end)


def _ring_route(
    location: Location, entry: Arm, exit_: Arm, stop: np.ndarray, exit_begin: np.ndarray, lateral_m: float
) -> tuple[np.ndarray, int, int]:
    """From the end of the entry lane ``stop`` (2,) onto the ring, counter-clockwise round it and off
    it to the start of the exit lane ``exit_begin`` (2,): points (K, 2), and the indices of the points
    where it joins and leaves the ring. ``lateral_m`` moves the ring towards its outer edge, as it
    moves the lanes."""
    radius = location.ring_radius_m + lateral_m
    joins_deg = entry.angle_deg + RING_BEND_DEG
    leaves_deg = exit_.angle_deg - RING_BEND_DEG
    span_deg = (leaves_deg - joins_deg) % 360.0
    angles = np.radians(joins_deg + np.linspace(0.0, span_deg, max(2, int(math.radians(span_deg) * radius / PATH_SAMPLE_SPACING_M) + 1)))
    ring = location.center + radius * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    onto = _arc_bezier(stop, -unit(entry.angle_deg), ring[0], unit(joins_deg + 90.0))
    off = _arc_bezier(ring[-1], unit(leaves_deg + 90.0), exit_begin, unit(exit_.angle_deg))
    return np.concatenate([onto[:-1], ring, off[1:]]), len(onto) - 1, len(onto) - 2 + len(ring)


def junction_route(location: Location, entry: Arm, exit_: Arm, lateral_m: float = 0.0) -> tuple[np.ndarray, int, int]:
    """The route through the junction from the end of the entry lane to the start of the exit lane:
    points (K, 2), and at a roundabout the indices where it joins and leaves the ring (else 0, 0)."""
    stop = location.lane_point(entry, location.junction_radius_m, True, lateral_m)
    exit_begin = location.lane_point(exit_, location.junction_radius_m, False, lateral_m)
    if location.is_roundabout:
        return _ring_route(location, entry, exit_, stop, exit_begin, lateral_m)
    return _arc_bezier(stop, -unit(entry.angle_deg), exit_begin, unit(exit_.angle_deg)), 0, 0


def vehicle_path(location: Location, entry: Arm, exit_: Arm, lateral_m: float = 0.0, extra_length_m: float = 0.0) -> Path:
    """The path from the view edge on ``entry`` through the junction to the view edge on ``exit_``.

    ``lateral_m`` shifts the path towards the lane's outer edge (bicycles ride there).
    """
    radius = location.junction_radius_m
    start = location.lane_point(entry, location.arm_length_m(entry) + extra_length_m, True, lateral_m)
    stop = location.lane_point(entry, radius, True, lateral_m)
    exit_begin = location.lane_point(exit_, radius, False, lateral_m)
    end = location.lane_point(exit_, location.arm_length_m(exit_) + extra_length_m, False, lateral_m)
    inbound = _segment(start, stop)
    turn, ring_join_index, ring_leave_index = junction_route(location, entry, exit_, lateral_m)
    outbound = _segment(exit_begin, end)
    points = np.concatenate([inbound, turn[1:-1], outbound])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    ring: dict[str, float] = {}
    if location.is_roundabout:
        ring_m = location.ring_radius_m + lateral_m
        ring = {
            "ring_join_m": float(arc[len(inbound) - 1 + ring_join_index]),
            "ring_leave_m": float(arc[len(inbound) - 1 + ring_leave_index]),
            "ring_origin_m": ring_m * math.radians((entry.angle_deg + RING_BEND_DEG) % 360.0),
            "ring_length_m": 2 * math.pi * ring_m,
        }
    return Path(
        points_m=points,
        entry_end_m=float(arc[len(inbound) - 1]) - (location.stop_line_m - radius),
        exit_start_m=float(arc[len(inbound) + len(turn) - 2]),
        **ring,
    )


def polyline_path(points: list[np.ndarray]) -> Path:
    """A path through the given corner points (pedestrians), densely resampled."""
    pieces = [_segment(a, b) for a, b in itertools.pairwise(points)]
    dense = np.concatenate([pieces[0]] + [piece[1:] for piece in pieces[1:]])
    return Path(points_m=dense, entry_end_m=0.0, exit_start_m=float("inf"))


CROSSING_101: Final[Location] = Location(
    location_id=101,
    name="Sample crossing (4 arms)",
    arms=(
        Arm("N", 112.0, minor=True),
        Arm("W", 201.0),
        Arm("S", 293.0, minor=True),
        Arm("E", 21.0),
    ),
    view_width_m=130.0,
    view_height_m=88.0,
)

T_JUNCTION_102: Final[Location] = Location(
    location_id=102,
    name="Sample T-junction",
    arms=(
        Arm("A", 148.0),
        Arm("B", 328.0),
        Arm("C", 62.0, minor=True),
    ),
    view_width_m=124.0,
    view_height_m=86.0,
    center_offset_m=(4.0, -12.0),
)

SAMPLE_LOCATIONS: Final[tuple[Location, ...]] = (CROSSING_101, T_JUNCTION_102)
"""The bundled sample's locations (data/sample)."""

# More junction layouts, generated on demand (``sample --locations``), not shipped: other angles,
# lane widths and arm counts, so a model of junction-relative inputs learns junctions, not one
# junction, and leave-one-location-out has junctions of each kind to hold out (#28).
SKEWED_CROSSING_103: Final[Location] = Location(
    location_id=103,
    name="Generated skewed crossing",
    arms=(Arm("A", 0.0), Arm("B", 70.0, minor=True), Arm("C", 180.0), Arm("D", 235.0, minor=True)),
    view_width_m=126.0,
    view_height_m=92.0,
    center_offset_m=(-6.0, 4.0),
    lane_width_m=3.25,
    junction_radius_m=12.0,
)
Y_JUNCTION_104: Final[Location] = Location(
    location_id=104,
    name="Generated Y-junction",
    arms=(Arm("A", 90.0), Arm("B", 215.0, minor=True), Arm("C", 330.0)),
    view_width_m=118.0,
    view_height_m=94.0,
    lane_width_m=3.75,
    junction_radius_m=10.0,
)
T_JUNCTION_105: Final[Location] = Location(
    location_id=105,
    name="Generated T-junction (narrow)",
    arms=(Arm("A", 40.0), Arm("B", 220.0), Arm("C", 310.0, minor=True)),
    view_width_m=120.0,
    view_height_m=90.0,
    center_offset_m=(5.0, 3.0),
    lane_width_m=3.0,
    junction_radius_m=9.0,
)
ROUNDABOUT_106: Final[Location] = Location(
    location_id=106,
    name="Generated roundabout",
    arms=(Arm("A", 15.0), Arm("B", 100.0), Arm("C", 190.0), Arm("D", 280.0)),
    view_width_m=132.0,
    view_height_m=104.0,
    center_offset_m=(3.0, -2.0),
    lane_width_m=3.5,
    junction_radius_m=24.0,
    ring_radius_m=14.0,
)
ROUNDABOUT_107: Final[Location] = Location(
    location_id=107,
    name="Generated roundabout (3 arms, wide)",
    arms=(Arm("A", 30.0), Arm("B", 150.0), Arm("C", 265.0)),
    view_width_m=140.0,
    view_height_m=110.0,
    center_offset_m=(-4.0, 3.0),
    lane_width_m=3.25,
    junction_radius_m=30.0,
    ring_radius_m=18.0,
)
ROUNDABOUT_108: Final[Location] = Location(
    location_id=108,
    name="Generated roundabout (5 arms)",
    arms=(Arm("A", 0.0), Arm("B", 72.0), Arm("C", 144.0), Arm("D", 216.0), Arm("E", 288.0)),
    view_width_m=150.0,
    view_height_m=120.0,
    center_offset_m=(2.0, 4.0),
    lane_width_m=3.5,
    junction_radius_m=32.0,
    ring_radius_m=20.0,
)
ROUNDABOUT_109: Final[Location] = Location(
    location_id=109,
    name="Generated mini roundabout (3 arms)",
    arms=(Arm("A", 90.0), Arm("B", 200.0), Arm("C", 340.0)),
    view_width_m=120.0,
    view_height_m=92.0,
    center_offset_m=(-3.0, -2.0),
    lane_width_m=3.25,
    junction_radius_m=20.0,
    ring_radius_m=11.0,
)
ROUNDABOUT_110: Final[Location] = Location(
    location_id=110,
    name="Generated roundabout (4 arms, skewed)",
    arms=(Arm("A", 40.0), Arm("B", 120.0), Arm("C", 225.0), Arm("D", 300.0)),
    view_width_m=130.0,
    view_height_m=104.0,
    lane_width_m=3.5,
    junction_radius_m=26.0,
    ring_radius_m=16.0,
)
LAYOUT_LOCATIONS: Final[tuple[Location, ...]] = (SKEWED_CROSSING_103, Y_JUNCTION_104, T_JUNCTION_105)
INTERSECTION_LOCATIONS: Final[tuple[Location, ...]] = SAMPLE_LOCATIONS + LAYOUT_LOCATIONS
"""The junctions the shipped model is trained on and leave-one-location-out holds out in turn."""
ROUNDABOUT_LOCATIONS: Final[tuple[Location, ...]] = (ROUNDABOUT_106, ROUNDABOUT_107, ROUNDABOUT_108, ROUNDABOUT_109, ROUNDABOUT_110)
"""Roundabouts, for measuring the model where the 2 s horizon meets a ring (``benchmarks/bench_roundabouts``):
not in the shipped model's training (README, "At a roundabout")."""
ALL_LOCATIONS: Final[tuple[Location, ...]] = INTERSECTION_LOCATIONS + ROUNDABOUT_LOCATIONS


def locations_by_id(location_ids: Sequence[int] | None) -> tuple[Location, ...]:
    """The generated locations of ``location_ids`` (in ALL_LOCATIONS order), or the sample's two
    when none is named; an IntentError naming the unknown ones and the known ones."""
    if not location_ids:
        return SAMPLE_LOCATIONS
    wanted = set(location_ids)
    chosen = tuple(location for location in ALL_LOCATIONS if location.location_id in wanted)
    unknown = wanted - {location.location_id for location in chosen}
    if unknown:
        known = ", ".join(str(location.location_id) for location in ALL_LOCATIONS)
        raise IntentError(f"Unknown sample location {', '.join(map(str, sorted(unknown)))} (known: {known}).")
    return chosen
