"""Generated lanelet2 maps of the ways real maps went wrong for ``roadmap-from-map``, with traffic.

Each scenario is a map drawn the way real maps are (consecutive lanelets share their end nodes,
so lanelet2's routing graph links them) plus vehicles driven along known routes, each with its
true maneuver at the location's junction. The real maps are licensed; these reproduce what their
plots showed:

- ``kinked_ring``: a roundabout whose ring links kink by 75 degrees at their joints;
- ``ring_and_t``: a roundabout with a T-junction 85 m down its east arm;
- ``curved_arms``: an intersection whose arms curve, so an arm's mean direction and its
  direction at the junction differ by 35 degrees or more;
- ``bays_and_driveway``: an intersection with a right-turn bay, a lane add and a driveway;
- ``ring_cut_tracks``: a roundabout whose recording starts or ends while vehicles circulate;
- guards of what already worked: ``two_lane_ring``, ``multi_lane_cross``, ``skewed_t``.

Truth: the maneuver of a route is read from the arms' directions where they meet the junction
(the contract's 45 / 135 degree cuts): the location's junction where the route crosses it, else
the other junction it crosses; a route that starts or ends inside the junction has no true
maneuver (``unknown``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

import numpy as np
import pandas as pd

from intent_core.constants import MANEUVER_UNKNOWN
from intent_core.data.recording import Recording, RecordingMeta, grouped_gradient
from intent_core.maps.lanelet_map import MapProjection
from intent_core.maps.lanelet_writer import LaneletDraft, LineDraft, write_lanelet_map
from intent_core.roadmap import maneuver_from_turn, wrap_deg_signed

LANE_WIDTH_M: Final[float] = 3.5
SAMPLE_SPACING_M: Final[float] = 2.0
"""Node spacing of straight bounds, as real maps draw them."""
JUNCTION_RADIUS_M: Final[float] = 12.0
"""Intersections: where the arms' lanes end and the connectors begin, from the centre."""
RING_RADIUS_M: Final[float] = 16.0
"""Roundabouts: the ring lane's centre line."""
RING_BEND_DEG: Final[float] = 25.0
"""A roundabout's entry joins the ring this far (counter-clockwise) past its arm, an exit leaves this far before."""
ARM_LENGTH_M: Final[float] = 70.0
FRAME_RATE_HZ: Final[float] = 25.0
SPEED_MPS: Final[float] = 8.0
VEHICLES_PER_ROUTE: Final[int] = 3
PATH_SMOOTHING_M: Final[float] = 6.0
ROAD_TAGS: Final[dict[str, str]] = {"type": "lanelet", "subtype": "road", "location": "urban", "one_way": "yes"}
PROJECTION: Final[MapProjection] = MapProjection(0.0, 0.0)


def _unit(angle_deg: float) -> np.ndarray:
    return np.array([math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))])


def _normal(direction: np.ndarray) -> np.ndarray:
    return np.array([-direction[1], direction[0]])


def _bezier(p0: np.ndarray, d0: np.ndarray, p3: np.ndarray, d3: np.ndarray, count: int = 10) -> np.ndarray:
    """A cubic Bezier from ``p0`` leaving along ``d0`` to ``p3`` arriving along ``d3``, (count, 2)."""
    reach = float(np.linalg.norm(p3 - p0)) * 0.4
    t = np.linspace(0.0, 1.0, count)[:, None]
    p1, p2 = p0 + reach * d0, p3 - reach * d3
    return np.asarray((1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t**2 * p2 + t**3 * p3)


def _offset(axis: np.ndarray, lateral_m: float | np.ndarray) -> np.ndarray:
    """``axis`` (N, 2) moved ``lateral_m`` (scalar or (N,)) to its left."""
    tangent = np.gradient(axis, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    return np.asarray(axis + np.asarray(lateral_m, dtype=float).reshape(-1, 1) * np.stack([-tangent[:, 1], tangent[:, 0]], axis=1))


@dataclass(frozen=True)
class Route:
    """A way through the map: its lanelets in order, the true maneuver, and where tracks are cut."""

    lanelets: tuple[str, ...]
    maneuver: str
    start_share: float = 0.0
    """Tracks start this share of the way along the route (0: at its start)."""
    end_share: float = 1.0


@dataclass
class ScenarioMap:
    """A map being drawn: its lines, lanelets (by key) with their centrelines, and its routes."""

    name: str
    lines: list[LineDraft] = field(default_factory=list)
    lanelets: dict[str, LaneletDraft] = field(default_factory=dict)
    centres: dict[str, np.ndarray] = field(default_factory=dict)
    """Where vehicles drive on each lanelet, (N, 2) in travel order."""
    bounds: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    routes: list[Route] = field(default_factory=list)
    arms: dict[str, float] = field(default_factory=dict)
    """The location junction's arms: the compass name a roadmap should give each, and its outward angle there."""

    def lanelet(
        self, key: str, left: np.ndarray, right: np.ndarray, *, left_line: str | None = None, centre: np.ndarray | None = None
    ) -> str:
        """Add a lanelet between two bounds (N, 2) in travel order (the left one may be an existing
        line, by key); vehicles drive midway between them unless ``centre`` says where."""
        self.lines.append(LineDraft(f"{key}_r", right, {"type": "line_thin", "subtype": "dashed"}))
        if left_line is None:
            self.lines.append(LineDraft(f"{key}_l", left, {"type": "line_thin", "subtype": "dashed"}))
        self.lanelets[key] = LaneletDraft(left_line or f"{key}_l", f"{key}_r", dict(ROAD_TAGS))
        self.bounds[key] = (left, right)
        if centre is None:
            count = max(len(left), len(right))
            resampled = [
                np.stack([np.interp(np.linspace(0, 1, count), np.linspace(0, 1, len(b)), b[:, k]) for k in (0, 1)], axis=1)
                for b in (left, right)
            ]
            centre = (resampled[0] + resampled[1]) / 2
        self.centres[key] = centre
        return key

    def start_of(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        """A lanelet's (left, right) bound points where it starts."""
        return self.bounds[key][0][0], self.bounds[key][1][0]

    def end_of(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        """A lanelet's (left, right) bound points where it ends."""
        return self.bounds[key][0][-1], self.bounds[key][1][-1]

    def write(self, path: Path) -> Path:
        """Write the map as a lanelet2 OSM file, nodes shared where lines meet."""
        write_lanelet_map(path, self.lines, list(self.lanelets.values()), PROJECTION, share_points=True)
        return path

    def route_path(self, route: Route) -> np.ndarray:
        """The centreline of a route, cut to its shares, (N, 2) about 0.5 m apart. It is smoothed
        over ``PATH_SMOOTHING_M``, so a change to a lane beside (no routing link) is a drive across."""
        pieces = [self.centres[key] for key in route.lanelets]
        points = np.concatenate([pieces[0], *[piece[1:] for piece in pieces[1:]]])
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
        keep = np.concatenate([[True], np.diff(arc) > 1e-6])
        points, arc = points[keep], arc[keep]
        along = np.arange(0.0, arc[-1], 0.5)
        path = np.stack([np.interp(along, arc, points[:, k]) for k in (0, 1)], axis=1)
        half = int(PATH_SMOOTHING_M / 0.5 / 2)
        padded = np.concatenate([np.repeat(path[:1], half, axis=0), path, np.repeat(path[-1:], half, axis=0)])
        kernel = np.ones(2 * half + 1) / (2 * half + 1)
        path = np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in (0, 1)], axis=1)
        first, last = int(route.start_share * len(path)), int(route.end_share * len(path))
        return path[first:last]


def true_maneuver(entry_arm_deg: float, exit_arm_deg: float) -> str:
    """The maneuver from arm ``entry_arm_deg`` to arm ``exit_arm_deg`` (arms point out of the junction)."""
    return maneuver_from_turn(float(wrap_deg_signed(exit_arm_deg - entry_arm_deg - 180.0)))


def _straight_axis(start: np.ndarray, angle_deg: float, length_m: float) -> np.ndarray:
    count = int(round(length_m / SAMPLE_SPACING_M)) + 1
    return np.asarray(start + np.linspace(0.0, length_m, count)[:, None] * _unit(angle_deg))


def _curved_axis(start: np.ndarray, angle_deg: float, length_m: float, curve_deg: float) -> np.ndarray:
    """An axis leaving ``start`` at ``angle_deg`` whose direction turns by ``curve_deg`` over its length."""
    count = int(round(length_m / SAMPLE_SPACING_M)) + 1
    directions = np.radians(angle_deg + np.linspace(0.0, curve_deg, count))
    steps = np.stack([np.cos(directions), np.sin(directions)], axis=1) * (length_m / (count - 1))
    return np.asarray(start + np.concatenate([[np.zeros(2)], np.cumsum(steps[:-1], axis=0)]))


@dataclass
class Arm:
    """One arm drawn: its axis outward from the junction, its angle there, and its lanelets' keys."""

    name: str
    angle_deg: float
    axis: np.ndarray
    inbound: list[str] = field(default_factory=list)
    """Inbound lanelets in travel order; the last ends at the junction."""
    outbound: list[str] = field(default_factory=list)
    """Outbound lanelets in travel order; the first starts at the junction."""


def _plain_arm(scenario: ScenarioMap, name: str, angle_deg: float, axis: np.ndarray, split_at: tuple[int, ...] = ()) -> Arm:
    """An arm with one lane each way, cut at the axis nodes ``split_at`` (counted from the junction)."""
    arm = Arm(name, angle_deg, axis)
    cuts = [0, *split_at, len(axis) - 1]
    w = LANE_WIDTH_M
    spans = list(itertools.pairwise(cuts))
    for k, (a, b) in enumerate(spans):
        arm.outbound.append(scenario.lanelet(f"{name}_out{k}", axis[a : b + 1], _offset(axis, -w)[a : b + 1]))
    for k, (a, b) in enumerate(reversed(spans)):
        arm.inbound.append(scenario.lanelet(f"{name}_in{k}", axis[a : b + 1][::-1], _offset(axis, w)[a : b + 1][::-1]))
    return arm


def _second_lanes(scenario: ScenarioMap, arm: Arm) -> tuple[str, str]:
    """A second lane each way beside an unsplit arm's first, sharing its bound: (inbound, outbound) keys."""
    w = LANE_WIDTH_M
    inbound = scenario.lanelet(
        f"{arm.name}_in0_2", _offset(arm.axis, w)[::-1], _offset(arm.axis, 2 * w)[::-1], left_line=f"{arm.name}_in0_r"
    )
    outbound = scenario.lanelet(f"{arm.name}_out0_2", _offset(arm.axis, -w), _offset(arm.axis, -2 * w), left_line=f"{arm.name}_out0_r")
    return inbound, outbound


def _direction(points: np.ndarray, at_end: bool) -> np.ndarray:
    step = points[-1] - points[-2] if at_end else points[1] - points[0]
    return np.asarray(step / np.linalg.norm(step))


def _link(scenario: ScenarioMap, key: str, from_key: str, to_key: str) -> str:
    """A connector lanelet from the end of lanelet ``from_key`` to the start of ``to_key``, its
    bounds curved between their end nodes (so the routing graph links all three)."""
    (left0, right0), (left1, right1) = scenario.end_of(from_key), scenario.start_of(to_key)
    into, out = _direction(scenario.centres[from_key], at_end=True), _direction(scenario.centres[to_key], at_end=False)
    return scenario.lanelet(key, _bezier(left0, into, left1, out), _bezier(right0, into, right1, out))


def _connect(scenario: ScenarioMap, entry: Arm, exit_: Arm, *, entry_key: str | None = None) -> str:
    """A connector from ``entry``'s inbound lane (or the lanelet ``entry_key``) to ``exit_``'s outbound lane."""
    start = entry_key or entry.inbound[-1]
    return _link(scenario, f"{entry_key or entry.name}_to_{exit_.name}", start, exit_.outbound[0])


def _intersection(
    name: str, arms: list[tuple[str, float, np.ndarray]], splits: dict[str, tuple[int, ...]] | None = None
) -> tuple[ScenarioMap, list[Arm]]:
    scenario = ScenarioMap(name, arms={arm_name: angle for arm_name, angle, _ in arms})
    drawn = [_plain_arm(scenario, arm_name, angle, axis, (splits or {}).get(arm_name, ())) for arm_name, angle, axis in arms]
    return scenario, drawn


def _intersection_routes(scenario: ScenarioMap, arms: list[Arm]) -> None:
    for entry in arms:
        for exit_ in arms:
            if exit_ is entry:
                continue
            connector = _connect(scenario, entry, exit_)
            scenario.routes.append(Route((*entry.inbound, connector, *exit_.outbound), true_maneuver(entry.angle_deg, exit_.angle_deg)))


def curved_arms() -> ScenarioMap:
    """A four-arm intersection whose east and west arms bend by 70 degrees over 70 m, the north one by -80."""
    arms = []
    for name, angle, curve in (("E", 0.0, 70.0), ("N", 90.0, -80.0), ("W", 180.0, 70.0), ("S", 270.0, 0.0)):
        arms.append((name, angle, _curved_axis(JUNCTION_RADIUS_M * _unit(angle), angle, ARM_LENGTH_M, curve)))
    scenario, drawn = _intersection("curved_arms", arms)
    _intersection_routes(scenario, drawn)
    return scenario


def bays_and_driveway() -> ScenarioMap:
    """A four-arm intersection: the south arm has a right-turn bay over its last 30 m, the east
    arm's outbound lane gains a second lane 20 m out, and a driveway leaves the west arm's
    outbound lane 36 m out (cars turn into it after crossing the junction)."""
    w = LANE_WIDTH_M
    axes = {
        name: _straight_axis(JUNCTION_RADIUS_M * _unit(angle), angle, ARM_LENGTH_M)
        for name, angle in (("E", 0.0), ("N", 90.0), ("W", 180.0), ("S", 270.0))
    }
    angles = {"E": 0.0, "N": 90.0, "W": 180.0, "S": 270.0}
    bay_node, add_node, drive_node = 15, 10, 18  # axis nodes (2 m apart) from the junction
    scenario, drawn = _intersection(
        "bays_and_driveway",
        [(n, angles[n], axes[n]) for n in ("E", "N", "W", "S")],
        {"S": (bay_node,), "E": (add_node,), "W": (drive_node,)},
    )
    arms = {arm.name: arm for arm in drawn}
    # The bay: it starts on the through lane's bounds (a fork) and shifts one lane to the kerb side
    # over 16 m, then runs beside the through lane to the junction.
    axis = arms["S"].axis[: bay_node + 1][::-1]
    shift = w * 0.5 * (1 - np.cos(np.pi * np.clip(np.arange(len(axis)) / 8.0, 0, 1)))
    kerb_side = _normal(_unit(270.0))
    bay = scenario.lanelet("S_bay", axis + shift[:, None] * kerb_side, axis + (w + shift)[:, None] * kerb_side)
    # The east arm's lane add: a second outbound lane beside the first from node add_node on, with
    # no predecessor (no vehicle is driven on it: it tests the map, not the tracks).
    east = arms["E"]
    scenario.lanelet("E_add", _offset(east.axis, -w)[add_node:], _offset(east.axis, -2 * w)[add_node:], left_line="E_out1_r")
    # The driveway: it forks off the west arm's first outbound piece and turns right, away from the road.
    west = arms["W"]
    node = west.axis[drive_node]
    along, left_side = _unit(180.0), _normal(_unit(180.0))
    drive_left = _bezier(node, along, node + 9.0 * along - 12.0 * left_side, -left_side)
    drive_right = _bezier(node - w * left_side, along, node + 5.5 * along - 12.0 * left_side, -left_side)
    driveway = scenario.lanelet("W_driveway", drive_left, drive_right)
    for entry in drawn:
        for exit_ in drawn:
            if exit_ is entry:
                continue
            maneuver = true_maneuver(entry.angle_deg, exit_.angle_deg)
            if entry.name == "S" and maneuver == "right":
                connector = _connect(scenario, entry, exit_, entry_key=bay)
                scenario.routes.append(Route((*entry.inbound[:-1], bay, connector, *exit_.outbound), maneuver))
                continue
            connector = _connect(scenario, entry, exit_)
            outbound = tuple(exit_.outbound)
            scenario.routes.append(Route((*entry.inbound, connector, *outbound), maneuver))
            if exit_.name == "W":
                scenario.routes.append(Route((*entry.inbound, connector, outbound[0], driveway), maneuver))
    return scenario


def _ring(
    scenario: ScenarioMap, arm_angles: dict[str, float], kink_deg: float = 0.0, lengths_m: dict[str, float] | None = None
) -> dict[str, tuple[str, ...]]:
    """A one-lane counter-clockwise ring split at every entry and exit node, and one entry and one
    exit lanelet per arm (``<arm>_in0``, ``<arm>_out0``, ``lengths_m`` long past the bend, default
    ``ARM_LENGTH_M``). Returns the ring lanelets from each arm's entry to each arm's exit, by
    ``"<entry>><exit>"``. ``kink_deg``: each ring lanelet's bounds end with a 0.3 m stretch turned
    by that much, as badly joined real maps draw them (vehicles still drive the circle)."""
    w = LANE_WIDTH_M
    nodes = sorted(
        [((a + RING_BEND_DEG) % 360.0, "join", n) for n, a in arm_angles.items()]
        + [((a - RING_BEND_DEG) % 360.0, "leave", n) for n, a in arm_angles.items()]
    )
    ring_keys = []
    for k, (start, _, _) in enumerate(nodes):
        end = nodes[(k + 1) % len(nodes)][0]
        end = end + 360.0 if end <= start else end
        angles = np.radians(np.linspace(start, end, max(3, int((end - start) / 6.0) + 1)))
        circle = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        inner, outer = (RING_RADIUS_M - w / 2) * circle, (RING_RADIUS_M + w / 2) * circle
        if kink_deg:
            tangent = np.array([-math.sin(angles[-1]), math.cos(angles[-1])])
            push = 0.3 * math.tan(math.radians(kink_deg)) * circle[-1]
            inner = np.concatenate([inner[:-1], [inner[-1] - 0.3 * tangent + push], inner[-1:]])
            outer = np.concatenate([outer[:-1], [outer[-1] - 0.3 * tangent + push], outer[-1:]])
        ring_keys.append(scenario.lanelet(f"ring{k}", inner, outer, centre=RING_RADIUS_M * circle))
    for name, angle in arm_angles.items():
        u, n = _unit(angle), _normal(_unit(angle))
        length = (lengths_m or {}).get(name, ARM_LENGTH_M)
        for inbound in (True, False):
            node_deg = angle + RING_BEND_DEG if inbound else angle - RING_BEND_DEG
            radial, tangent = _unit(node_deg), _unit(node_deg + 90.0)
            inner_node, outer_node = (RING_RADIUS_M - w / 2) * radial, (RING_RADIUS_M + w / 2) * radial
            side = n * 2.2 * (1 if inbound else -1)
            near = (RING_RADIUS_M + 12.0) * u + side
            straight = np.linspace((RING_RADIUS_M + 12.0 + length) * u + side, near, int(length / SAMPLE_SPACING_M) + 1)
            if inbound:
                heading = -u
                left = np.concatenate(
                    [_offset(straight, w / 2)[:-1], _bezier(near + (w / 2) * _normal(heading), heading, inner_node, tangent)]
                )
                right = np.concatenate(
                    [_offset(straight, -w / 2)[:-1], _bezier(near - (w / 2) * _normal(heading), heading, outer_node, tangent)]
                )
                scenario.lanelet(f"{name}_in0", left, right)
            else:
                straight = straight[::-1]
                left = np.concatenate([_bezier(inner_node, tangent, near + (w / 2) * n, u), _offset(straight, w / 2)[1:]])
                right = np.concatenate([_bezier(outer_node, tangent, near - (w / 2) * n, u), _offset(straight, -w / 2)[1:]])
                scenario.lanelet(f"{name}_out0", left, right)
    joins = {name: next(k for k, node in enumerate(nodes) if node[1:] == ("join", name)) for name in arm_angles}
    leaves = {name: next(k for k, node in enumerate(nodes) if node[1:] == ("leave", name)) for name in arm_angles}
    between: dict[str, tuple[str, ...]] = {}
    for entry in arm_angles:
        for exit_ in arm_angles:
            k, chain = joins[entry], []
            while True:
                chain.append(ring_keys[k])
                k = (k + 1) % len(ring_keys)
                if k == leaves[exit_]:
                    break
            between[f"{entry}>{exit_}"] = tuple(chain)
    return between


def _ring_route(between: dict[str, tuple[str, ...]], entry: str, exit_: str, arm_angles: dict[str, float]) -> Route:
    maneuver = "u_turn" if entry == exit_ else true_maneuver(arm_angles[entry], arm_angles[exit_])
    return Route((f"{entry}_in0", *between[f"{entry}>{exit_}"], f"{exit_}_out0"), maneuver)


ROUNDABOUT_ARMS: Final[dict[str, float]] = {"E": 0.0, "N": 90.0, "W": 180.0, "S": 270.0}


def kinked_ring() -> ScenarioMap:
    """A four-arm roundabout whose ring lanelets kink by 75 degrees at every joint."""
    scenario = ScenarioMap("kinked_ring", arms=dict(ROUNDABOUT_ARMS))
    between = _ring(scenario, ROUNDABOUT_ARMS, kink_deg=75.0)
    scenario.routes = [_ring_route(between, a, b, ROUNDABOUT_ARMS) for a in ROUNDABOUT_ARMS for b in ROUNDABOUT_ARMS]
    return scenario


def ring_cut_tracks() -> ScenarioMap:
    """A four-arm roundabout; besides whole routes, tracks that start or end while circulating
    (the recording's first or last frame catches them in the ring): they have no true maneuver."""
    scenario = ScenarioMap("ring_cut_tracks", arms=dict(ROUNDABOUT_ARMS))
    between = _ring(scenario, ROUNDABOUT_ARMS)
    for entry in ROUNDABOUT_ARMS:
        for exit_ in ROUNDABOUT_ARMS:
            route = _ring_route(between, entry, exit_, ROUNDABOUT_ARMS)
            scenario.routes.append(route)
            lengths = np.array([np.linalg.norm(np.diff(scenario.centres[key], axis=0), axis=1).sum() for key in route.lanelets])
            # Halfway round the ring, as a share of the whole route.
            middle = (lengths[0] + lengths[1:-1].sum() / 2) / lengths.sum()
            scenario.routes.append(Route(route.lanelets, MANEUVER_UNKNOWN, start_share=middle))
            scenario.routes.append(Route(route.lanelets, MANEUVER_UNKNOWN, end_share=middle))
    return scenario


def two_lane_ring() -> ScenarioMap:
    """A four-arm roundabout with a second, inner ring lane (reached by changing lanes, as the
    routing graph has no link to it) and a second entry lane on the kerb side that narrows into
    the first where it bends into the ring (it shares the first's bound, no node links it on).
    A third of the vehicles circulate on the inner lane, a third enter on the kerb-side lane."""
    w = LANE_WIDTH_M
    scenario = ScenarioMap("two_lane_ring", arms=dict(ROUNDABOUT_ARMS))
    between = _ring(scenario, ROUNDABOUT_ARMS)
    ring_keys = sorted((key for key in scenario.centres if key.startswith("ring")), key=lambda key: int(key[4:]))
    inner_of = {}
    for key in ring_keys:
        outer_left = scenario.bounds[key][0]
        radial = outer_left / np.linalg.norm(outer_left, axis=1, keepdims=True)
        centre = (RING_RADIUS_M - w) * radial
        inner_of[key] = scenario.lanelet(f"{key}_inner", (RING_RADIUS_M - 1.5 * w) * radial, outer_left, centre=centre)
    for name, angle in ROUNDABOUT_ARMS.items():
        entry = f"{name}_in0"
        right = scenario.bounds[entry][1]
        # The kerb-side lane: one lane further out along the straight part (inbound lanes lie on
        # the arm's left-normal side), then narrowing to the first lane's merge node.
        kerb_side = _normal(_unit(angle))
        straight = int(ARM_LENGTH_M / SAMPLE_SPACING_M)
        kerb_right = np.concatenate([right[:straight] + w * kerb_side, right[straight:]])
        scenario.lanelet(f"{entry}_kerb", right, kerb_right, left_line=f"{entry}_r")
    for entry in ROUNDABOUT_ARMS:
        for exit_ in ROUNDABOUT_ARMS:
            route = _ring_route(between, entry, exit_, ROUNDABOUT_ARMS)
            ring = route.lanelets[1:-1]
            scenario.routes.append(route)
            scenario.routes.append(Route((f"{entry}_in0_kerb", *route.lanelets[1:]), route.maneuver))
            if len(ring) >= 3:  # far enough round to move in and out again
                inner = (ring[0], *(inner_of[key] for key in ring[1:-1]), ring[-1])
                scenario.routes.append(Route((route.lanelets[0], *inner, route.lanelets[-1]), route.maneuver))
    return scenario


T_DISTANCE_M: Final[float] = 85.0
"""How far east of the ring's centre the second junction (a T) lies."""


def ring_and_t() -> ScenarioMap:
    """A four-arm roundabout whose east arm meets a north-south road in a T, 85 m from the ring's
    centre. Routes cross the ring, the ring and the T (their maneuver is the ring's), or only the
    T (their maneuver is the T's)."""
    t_half = 10.0
    scenario = ScenarioMap("ring_and_t", arms=dict(ROUNDABOUT_ARMS))
    link_m = T_DISTANCE_M - t_half - (RING_RADIUS_M + 12.0)
    between = _ring(scenario, ROUNDABOUT_ARMS, lengths_m={"E": link_m})
    t_centre = np.array([T_DISTANCE_M, 0.0])
    t_arms = {
        name: _plain_arm(scenario, name, angle, _straight_axis(t_centre + t_half * _unit(angle), angle, ARM_LENGTH_M))
        for name, angle in (("TN", 90.0), ("TS", 270.0))
    }
    into_t = {name: _link(scenario, f"link_to_{name}", "E_out0", arm.outbound[0]) for name, arm in t_arms.items()}
    from_t = {name: _link(scenario, f"{name}_to_link", arm.inbound[-1], "E_in0") for name, arm in t_arms.items()}
    for name, arm in t_arms.items():
        other = t_arms["TS" if name == "TN" else "TN"]
        # Only the T: labelled there (its own arms are regions of their own), straight on.
        scenario.routes.append(Route((*arm.inbound, _connect(scenario, arm, other), *other.outbound), "straight"))
    for entry in ROUNDABOUT_ARMS:
        for exit_ in ROUNDABOUT_ARMS:
            if entry == exit_ == "E":
                continue
            route = _ring_route(between, entry, exit_, ROUNDABOUT_ARMS)
            if exit_ == "E":
                for name, arm in t_arms.items():
                    scenario.routes.append(Route((*route.lanelets, into_t[name], *arm.outbound), route.maneuver))
            elif entry == "E":
                for name, arm in t_arms.items():
                    scenario.routes.append(Route((*arm.inbound, from_t[name], *route.lanelets), route.maneuver))
            else:
                scenario.routes.append(route)
    return scenario


def multi_lane_cross() -> ScenarioMap:
    """A four-arm intersection whose east-west road has two lanes each way, every lane with its
    own connectors (the left lane turns left or goes straight, the right lane goes straight or
    turns right); the minor arms have one lane each way."""
    angles = {"E": 0.0, "N": 90.0, "W": 180.0, "S": 270.0}
    scenario, drawn = _intersection(
        "multi_lane_cross", [(n, angles[n], _straight_axis(15.0 * _unit(angles[n]), angles[n], ARM_LENGTH_M)) for n in angles]
    )
    arms = {arm.name: arm for arm in drawn}
    lanes_in = {name: [arm.inbound[-1]] for name, arm in arms.items()}
    lanes_out = {name: [arm.outbound[0]] for name, arm in arms.items()}
    for name in ("E", "W"):
        inbound, outbound = _second_lanes(scenario, arms[name])
        lanes_in[name].append(inbound)
        lanes_out[name].append(outbound)
    for entry in drawn:
        for exit_ in drawn:
            if exit_ is entry:
                continue
            maneuver = true_maneuver(entry.angle_deg, exit_.angle_deg)
            pairs: list[tuple[int, int]]
            if maneuver == "straight":
                pairs = [(k, k) for k in range(min(len(lanes_in[entry.name]), len(lanes_out[exit_.name])))]
            elif maneuver == "left":
                pairs = [(0, 0)]
            else:  # right: from the kerb-side lane into the kerb-side lane
                pairs = [(len(lanes_in[entry.name]) - 1, len(lanes_out[exit_.name]) - 1)]
            for lane_in, lane_out in pairs:
                start, end = lanes_in[entry.name][lane_in], lanes_out[exit_.name][lane_out]
                connector = _link(scenario, f"{start}_to_{end}", start, end)
                scenario.routes.append(Route((start, connector, end), maneuver))
    return scenario


def skewed_t() -> ScenarioMap:
    """A T-junction whose stem meets the through road at 60 degrees, and whose through road bends
    by 20 degrees at the junction."""
    arms = [("E", 10.0), ("W", 170.0), ("SW", 240.0)]
    scenario, drawn = _intersection(
        "skewed_t", [(name, angle, _straight_axis(12.0 * _unit(angle), angle, ARM_LENGTH_M)) for name, angle in arms]
    )
    _intersection_routes(scenario, drawn)
    return scenario


SCENARIOS: Final[dict[str, Callable[[], ScenarioMap]]] = {
    "kinked_ring": kinked_ring,
    "ring_and_t": ring_and_t,
    "curved_arms": curved_arms,
    "bays_and_driveway": bays_and_driveway,
    "ring_cut_tracks": ring_cut_tracks,
    "multi_lane_cross": multi_lane_cross,
    "skewed_t": skewed_t,
    "two_lane_ring": two_lane_ring,
}


def scenario_recording(scenario: ScenarioMap, location_id: int = 1, seed: int = 0) -> tuple[Recording, pd.DataFrame]:
    """Vehicles driven along the scenario's routes (``VEHICLES_PER_ROUTE`` each, lateral wander and
    heading noise), as a recording at ``FRAME_RATE_HZ``, and the truth: trackId, maneuver."""
    rng = np.random.default_rng(seed)
    pieces, truth = [], []
    track_id = 0
    for route in scenario.routes:
        path = scenario.route_path(route)
        for _ in range(VEHICLES_PER_ROUTE):
            speed = SPEED_MPS * rng.uniform(0.8, 1.2)
            arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
            times = np.arange(0.0, arc[-1] / speed, 1.0 / FRAME_RATE_HZ)
            along = times * speed
            xy = np.stack([np.interp(along, arc, path[:, k]) for k in (0, 1)], axis=1)
            direction = np.gradient(xy, axis=0)
            heading = np.degrees(np.arctan2(direction[:, 1], direction[:, 0]))
            normal = np.stack([-np.sin(np.radians(heading)), np.cos(np.radians(heading))], axis=1)
            wander = rng.uniform(-0.4, 0.4) + 0.2 * np.sin(along / rng.uniform(8.0, 15.0))
            xy = xy + wander[:, None] * normal
            start_frame = int(rng.integers(0, 500))
            pieces.append(
                pd.DataFrame(
                    {
                        "trackId": track_id,
                        "frame": start_frame + np.arange(len(times)),
                        "xCenter": xy[:, 0],
                        "yCenter": xy[:, 1],
                        "heading": (heading + rng.normal(0.0, 1.5, len(times))) % 360.0,
                    }
                )
            )
            truth.append({"trackId": track_id, "maneuver": route.maneuver})
            track_id += 1
    tracks = pd.concat(pieces, ignore_index=True)
    group = tracks["trackId"].to_numpy()
    for axis, column in (("x", "xCenter"), ("y", "yCenter")):
        velocity = grouped_gradient(tracks[column].to_numpy(), group) * FRAME_RATE_HZ
        tracks[f"{axis}Velocity"] = velocity
        tracks[f"{axis}Acceleration"] = grouped_gradient(velocity, group) * FRAME_RATE_HZ
    heading = np.radians(tracks["heading"].to_numpy())
    cos_h, sin_h = np.cos(heading), np.sin(heading)
    vx, vy, ax, ay = (tracks[c].to_numpy() for c in ("xVelocity", "yVelocity", "xAcceleration", "yAcceleration"))
    tracks["lonVelocity"], tracks["latVelocity"] = vx * cos_h + vy * sin_h, -vx * sin_h + vy * cos_h
    tracks["lonAcceleration"], tracks["latAcceleration"] = ax * cos_h + ay * sin_h, -ax * sin_h + ay * cos_h
    tracks["width"], tracks["length"] = 1.8, 4.5
    tracks["recordingId"] = 1
    tracks["trackLifetime"] = tracks.groupby("trackId").cumcount()
    meta_rows = tracks.groupby("trackId")["frame"].agg(["min", "max", "size"]).reset_index()
    tracks_meta = pd.DataFrame(
        {
            "recordingId": 1,
            "trackId": meta_rows["trackId"],
            "initialFrame": meta_rows["min"],
            "finalFrame": meta_rows["max"],
            "numFrames": meta_rows["size"],
            "width": 1.8,
            "length": 4.5,
            "class": "car",
        }
    )
    meta = RecordingMeta(
        recording_id=1, location_id=location_id, frame_rate_hz=FRAME_RATE_HZ, speed_limit_mps=13.9, weekday="monday", start_time="08:00",
        duration_s=float(tracks["frame"].max() + 1) / FRAME_RATE_HZ, num_tracks=track_id, num_vehicles=track_id, num_vrus=0,
        lat_location=0.0, lon_location=0.0, x_utm_origin=0.0, y_utm_origin=0.0, ortho_px_to_meter=0.1,
    )  # fmt: skip
    return Recording(meta=meta, tracks_meta=tracks_meta, tracks=tracks.sort_values(["trackId", "frame"], ignore_index=True)), pd.DataFrame(
        truth
    )


@dataclass(frozen=True)
class Agreement:
    """Labels against the truth: ``agreement`` over the decided tracks (a decided track with no
    true maneuver counts as wrong), ``unknown_share`` over the tracks that have a true maneuver."""

    decided: int
    agreement: float
    unknown_share: float
    with_truth: int


def score_labels(labels: pd.DataFrame, truth: pd.DataFrame) -> Agreement:
    """Compare a labels table (trackId, maneuver) with ``scenario_recording``'s truth."""
    merged = labels[["trackId", "maneuver"]].merge(truth, on="trackId", suffixes=("", "_true"))
    decided = merged[merged["maneuver"] != MANEUVER_UNKNOWN]
    known = merged[merged["maneuver_true"] != MANEUVER_UNKNOWN]
    return Agreement(
        decided=len(decided),
        agreement=float((decided["maneuver"] == decided["maneuver_true"]).mean()) if len(decided) else float("nan"),
        unknown_share=float((known["maneuver"] == MANEUVER_UNKNOWN).mean()) if len(known) else float("nan"),
        with_truth=len(known),
    )
