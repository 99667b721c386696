"""A starting roadmap from a lanelet2 map: one region per approach arm and direction.

The method, chosen by measurement (``benchmarks/bench_roadmap_from_map.py``, whose generated
maps reproduce what went wrong on real ones):

1. The lanelets cars drive on, joined into a successor graph: lanelet2's routing graph (vehicle
   rules), merged with a geometric join where one lanelet's centreline ends within
   ``JOIN_TOLERANCE_M`` of where the next one starts, in a compatible direction (maps whose lanes
   meet without sharing nodes, or that the routing graph cannot read).
2. Every junction of the map: a roundabout's ring (a directed cycle no wider than
   ``MAX_RING_DIAMETER_M``); lanelets whose centrelines cross at a real angle; the branches of a
   fork (or a merge) whose branches part by ``BRANCH_SPLIT_DEG`` or more, where a branch turns by
   ``BRANCH_TURN_DEG`` or more (a turn bay or a lane add parts by less; the road that runs on past
   a driveway turns by less), as far as it turns; and any lanelet that lies inside a junction's
   hull (a straight connector nothing crosses). Lanelets are judged in pieces of at most
   ``MAX_PIECE_M``, so one drawn through or out of a junction is junction only inside it.
   Junction pieces within ``JUNCTION_JOIN_M`` are one junction.
3. The location's junction is the one most traffic crosses, where the recording's vehicles are
   given, else the map's main one: its ring, else the one with the most lanelets into and out of
   it. The roadmap records which rule chose it.
4. Its arms: the lanelets reached from it along successors and predecessors without entering any
   junction, so another junction ends an arm. A lanelet is inbound when it takes its traffic
   closer to the junction's centre, outbound otherwise. Inbound lanelets side by side (a shared
   bound or touching areas) or in a chain are one region; so are outbound ones.
5. A region's polygon is the union of its lanelets' areas, widened by ``LANE_MARGIN_M`` and
   clipped by every junction's area. Its heading range is centred on its lanes' direction
   ``HEADING_WINDOW_M`` from the junction (not the mean over a curved arm, nor the last metres
   that bend into a ring), so the transition maneuver is read from where the arm meets the
   junction; it is wide enough for every centreline direction of the region plus
   ``HEADING_MARGIN_DEG`` each side, at most ``2 * MAX_HEADING_HALF_WIDTH_DEG``.
6. Region ids are the compass bearing of the arm from the junction's centre (``N_in``,
   ``SW_out``, ...), numbered when two arms share one: an arm's entry and exit share a name.
7. The other junctions at the ends of its arms get regions for their own arms (``J2_N_in``, ...),
   so a vehicle that crosses only them is labelled there; a vehicle that crosses one and the
   location's junction is labelled at the location's: transitions give each such (entry, exit)
   pair the maneuver of the location's entry and exit it passes through.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Final

import numpy as np
import shapely

from intent_core.maps.lanelet_map import LaneletMap, MapError, MapLanelet
from intent_core.roadmap import MAX_POLYGON_VERTICES, HeadingRange, Road, Roadmap, Transition, maneuver_from_turn, wrap_deg_signed

JOIN_TOLERANCE_M: Final[float] = 1.0
"""How close one lanelet's end and the next one's start must be to count as connected."""
JOIN_MAX_TURN_DEG: Final[float] = 60.0
"""Connected lanelets continue in about the same direction (not a lane of the opposite way)."""
DIRECTION_SPAN_M: Final[float] = 2.0
"""A centreline's direction at an end is taken over this length: a stray last node does not turn it."""
HEADING_MARGIN_DEG: Final[float] = 30.0
"""Added on each side of a region's centreline directions: lane changes, wander, tracker noise."""
MAX_HEADING_HALF_WIDTH_DEG: Final[float] = 60.0
"""A region's range is at most 120 degrees wide: a circulating or crossing vehicle's heading stays out."""
HEADING_WINDOW_M: Final[tuple[float, float]] = (10.0, 30.0)
"""Where an arm's direction is read: this far from the junction's area (nearer where the arm is shorter)."""
LANE_MARGIN_M: Final[float] = 0.5
"""Regions reach this far past the lane bounds: a vehicle's centre drifts over a kerb line."""
SIMPLIFY_TOLERANCE_M: Final[float] = 0.05
BRANCH_SPLIT_DEG: Final[float] = 30.0
"""A fork whose branches end (a merge whose branches start) this far apart in direction is a junction's."""
BRANCH_TURN_DEG: Final[float] = 15.0
"""At such a fork, a branch turning at least this much from the lane it leaves is junction; the one running on is not."""
SETTLED_DEG: Final[float] = 10.0
"""A turning branch is junction until its direction comes this close to the one it ends in."""
CROSSING_MIN_DEG: Final[float] = 20.0
"""Centrelines that cross at a smaller angle are lanes drawn over each other, not a crossing."""
JUNCTION_JOIN_M: Final[float] = 5.0
"""Junction lanelets this close to each other belong to one junction."""
INSIDE_SHARE: Final[float] = 0.8
"""A lanelet with this share of its centreline inside a junction's hull is part of that junction."""
HULL_MARGIN_M: Final[float] = 1.0
MAX_RING_DIAMETER_M: Final[float] = 150.0
"""A directed cycle wider than this is a loop of streets (a block), not a roundabout's ring."""
ARM_GAP_DEG: Final[float] = 25.0
"""Regions whose bearings from the centre lie closer than this are one arm (its entry and exit)."""
TRAFFIC_MARGIN_M: Final[float] = 3.0
"""Vehicle positions this close to a junction's area count as its traffic."""
MAX_PIECE_M: Final[float] = 10.0
"""Lanelets are cut into pieces no longer than this: one drawn through a junction is junction only inside it."""
COMPASS: Final[tuple[str, ...]] = ("E", "NE", "N", "NW", "W", "SW", "S", "SE")
METHOD: Final[str] = "lanelet arms v2"

LEFT_OUT_REASONS: Final[Mapping[str, str]] = {
    "junction": "the location's junction box",
    "other_junction": "another junction of the map",
    "not_connected": "beyond another junction, or not connected to the location's junction",
    "not_for_vehicles": "not for vehicles (crosswalks, walkways, bicycle lanes, ...)",
    "degenerate": "a centreline without length",
}
"""Why a lanelet of the map is in no region, for people (the keys are those of ``MapAnalysis.left_out``)."""


@dataclass(frozen=True)
class ArmRegion:
    """One region found in the map, before it becomes a road."""

    inbound: bool
    lanelet_ids: tuple[int, ...]
    polygon: shapely.Polygon
    heading: HeadingRange
    bearing_deg: float
    """Bearing of the region from its junction's centre, where it meets the junction."""
    pieces: frozenset[int] = frozenset()
    """The lanelet pieces it is made of (indices into the analysed pieces)."""
    junction: int = 0
    """Index of its junction in ``MapAnalysis.junctions``."""


@dataclass(frozen=True)
class Junction:
    """One junction of the map: its lanelets (indices into the analysed lanelets) and its area."""

    members: frozenset[int]
    ring: bool
    area: Any
    """The union of its lanelets' areas (a shapely geometry)."""
    connections: int
    """Lanelets outside it that lead into or out of it."""

    @property
    def centre_m(self) -> np.ndarray:
        """The centroid of its area, (2,)."""
        return np.array(self.area.centroid.coords[0])


@dataclass(frozen=True)
class MapAnalysis:
    """What the method found in a map: the regions, every junction, and the one taken."""

    regions: list[ArmRegion]
    """The location junction's regions."""
    side_regions: list[ArmRegion]
    """The regions of the other junctions at the ends of its arms (their arms not shared with it)."""
    transitions: list[tuple[ArmRegion, ArmRegion, str]]
    """(entry, exit, maneuver) where one of them is a side region: the maneuver at the location's junction."""
    junctions: list[Junction]
    main: int
    """Index into ``junctions`` of the location's junction."""
    rule: str
    """Which rule chose it, for people."""
    left_out: dict[str, int]
    """Lanelets of the map in no region, counted by reason (keys of ``LEFT_OUT_REASONS``)."""
    successor_source: str
    traffic_counts: list[int] | None
    junction_lanelets: int
    """How many of the map's lanelets (not pieces) the location's junction holds."""
    """Vehicle positions at each junction, where traffic was given."""

    @property
    def junction(self) -> Junction:
        """The location's junction."""
        return self.junctions[self.main]


def _direction_deg(points: np.ndarray, at_end: bool) -> float:
    """Direction of travel at a polyline's end (or start), over its last (first) ``DIRECTION_SPAN_M``."""
    ordered = points[::-1] if at_end else points
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ordered, axis=0), axis=1))])
    span = min(DIRECTION_SPAN_M, float(arc[-1]))
    far = np.array([np.interp(span, arc, ordered[:, 0]), np.interp(span, arc, ordered[:, 1])])
    segment = ordered[0] - far if at_end else far - ordered[0]
    return math.degrees(math.atan2(segment[1], segment[0])) % 360.0


def _turn_deg(from_deg: float, to_deg: float) -> float:
    """The size of the turn between two directions, in [0, 180]."""
    return abs(float(wrap_deg_signed(to_deg - from_deg)))


def successor_graph(lanelets: tuple[MapLanelet, ...], routed: Mapping[int, Sequence[int]] | None = None) -> list[list[int]]:
    """For each lanelet (by index), the indices of the lanelets that continue it: the geometric
    join, merged with ``routed`` (lanelet ids of lanelet2's routing graph) where it is given."""
    starts = np.array([lanelet.centre_m[0] for lanelet in lanelets]).reshape(-1, 2)
    index_of = {lanelet.id: i for i, lanelet in enumerate(lanelets)}
    successors: list[list[int]] = []
    for i, lanelet in enumerate(lanelets):
        near = np.flatnonzero(np.linalg.norm(starts - lanelet.centre_m[-1], axis=1) <= JOIN_TOLERANCE_M)
        end_dir = _direction_deg(lanelet.centre_m, at_end=True)
        joined = {
            int(j) for j in near if j != i and _turn_deg(end_dir, _direction_deg(lanelets[j].centre_m, at_end=False)) <= JOIN_MAX_TURN_DEG
        }
        if routed is not None:
            joined |= {index_of[other] for other in routed.get(lanelet.id, ()) if other in index_of and index_of[other] != i}
        successors.append(sorted(joined))
    return successors


def _cut(points: np.ndarray, fractions: np.ndarray) -> list[np.ndarray]:
    """A polyline (N, 2) cut at ``fractions`` (K + 1,) of its length, from 0 to 1: K pieces, each
    with the cut points interpolated, so neighbours share their end points."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    at = fractions * arc[-1]
    pieces = []
    for start, end in itertools.pairwise(at):
        inside = (arc > start) & (arc < end)
        ends = [np.array([np.interp(a, arc, points[:, 0]), np.interp(a, arc, points[:, 1])]) for a in (start, end)]
        pieces.append(np.vstack([ends[0], points[inside], ends[1]]))
    return pieces


def split_lanelets(
    lanelets: tuple[MapLanelet, ...], successors: list[list[int]]
) -> tuple[tuple[MapLanelet, ...], list[list[int]], list[int]]:
    """Every lanelet cut into pieces of at most ``MAX_PIECE_M`` (bounds cut at the same shares of
    their length), the pieces' successor graph, and the index of the lanelet each piece is of.
    A piece keeps its lanelet's id, bounds' ids and tags."""
    pieces: list[MapLanelet] = []
    owner: list[int] = []
    first: list[int] = []
    for i, lanelet in enumerate(lanelets):
        count = max(1, math.ceil(lanelet.length_m / MAX_PIECE_M))
        fractions = np.linspace(0.0, 1.0, count + 1)
        first.append(len(pieces))
        if count == 1:
            pieces.append(lanelet)
        else:
            for centre, left, right in zip(
                _cut(lanelet.centre_m, fractions), _cut(lanelet.left_m, fractions), _cut(lanelet.right_m, fractions), strict=True
            ):
                pieces.append(MapLanelet(lanelet.id, left, right, centre, lanelet.left_id, lanelet.right_id, lanelet.tags))
        owner += [i] * count
    piece_successors: list[list[int]] = []
    for k, i in enumerate(owner):
        last = k + 1 == len(owner) or owner[k + 1] != i
        piece_successors.append(sorted(first[j] for j in successors[i]) if last else [k + 1])
    return tuple(pieces), piece_successors, owner


def _predecessors(successors: list[list[int]]) -> list[list[int]]:
    """For each lanelet (by index), the indices of the lanelets it continues."""
    predecessors: list[list[int]] = [[] for _ in successors]
    for i, nexts in enumerate(successors):
        for j in nexts:
            predecessors[j].append(i)
    return predecessors


def _rings(lanelets: tuple[MapLanelet, ...], successors: list[list[int]]) -> list[set[int]]:
    """The lanelets of each roundabout ring: strongly connected components of more than one
    lanelet, no wider than ``MAX_RING_DIAMETER_M``."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    count = len(successors)
    rows = [i for i, nexts in enumerate(successors) for _ in nexts]
    cols = [j for nexts in successors for j in nexts]
    graph = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(count, count))
    _, component = connected_components(graph, directed=True, connection="strong")
    rings = []
    for label in np.unique(component):
        members = np.flatnonzero(component == label)
        if len(members) < 2:
            continue
        points = np.concatenate([lanelets[i].centre_m for i in members])
        if float(np.ptp(points, axis=0).max()) <= MAX_RING_DIAMETER_M:
            rings.append({int(i) for i in members})
    return rings


def _direction_at_deg(line: shapely.LineString, point: shapely.Point) -> float:
    """Direction of a line where it passes ``point``."""
    along = line.project(point)
    before, after = line.interpolate(max(along - 0.5, 0.0)), line.interpolate(min(along + 0.5, line.length))
    return math.degrees(math.atan2(after.y - before.y, after.x - before.x)) % 360.0


def _crossing(lanelets: tuple[MapLanelet, ...], successors: list[list[int]], ignore: set[int]) -> set[int]:
    """Lanelets whose centreline crosses another's at ``CROSSING_MIN_DEG`` or more (neither
    continuing the other, neither in ``ignore``)."""
    if not lanelets:
        return set()
    lines = [shapely.LineString(lanelet.centre_m) for lanelet in lanelets]
    tree = shapely.STRtree(lines)
    crossing: set[int] = set()
    for a, b in tree.query(lines, predicate="crosses").T:
        a, b = int(a), int(b)
        if a >= b or a in ignore or b in ignore or b in successors[a] or a in successors[b]:
            continue
        meeting = lines[a].intersection(lines[b])
        points = list(getattr(meeting, "geoms", [meeting]))
        point = points[0] if isinstance(points[0], shapely.Point) else points[0].centroid
        if _turn_deg(_direction_at_deg(lines[a], point), _direction_at_deg(lines[b], point)) >= CROSSING_MIN_DEG:
            crossing |= {a, b}
    return crossing


def _parting_branches(
    lanelets: tuple[MapLanelet, ...], successors: list[list[int]], predecessors: list[list[int]], ignore: set[int], owner: list[int]
) -> set[int]:
    """Branches of the forks and merges that part: their far ends point ``BRANCH_SPLIT_DEG`` apart,
    and the branch itself turns ``BRANCH_TURN_DEG`` or more. Forks and merges of a ring are its own.

    ``owner``: the lanelet each piece is of; a branch is judged and marked whole, all its pieces."""
    pieces_of: dict[int, list[int]] = {}
    for k, whole in enumerate(owner):
        pieces_of.setdefault(whole, []).append(k)
    marked: set[int] = set()
    for i, lanelet in enumerate(lanelets):
        if i in ignore:
            continue
        for branches, at_end, reference in (
            (successors[i], True, _direction_deg(lanelet.centre_m, at_end=True)),
            (predecessors[i], False, _direction_deg(lanelet.centre_m, at_end=False)),
        ):
            branches = [j for j in branches if j not in ignore]
            if len(branches) < 2:
                continue
            # A fork's branches are told apart where they end; a merge's where they start.
            ends = [pieces_of[owner[j]][-1 if at_end else 0] for j in branches]
            far = [_direction_deg(lanelets[k].centre_m, at_end=at_end) for k in ends]
            split = max(_turn_deg(p, q) for p in far for q in far)
            if split >= BRANCH_SPLIT_DEG:
                for j, direction in zip(branches, far, strict=True):
                    if _turn_deg(reference, direction) >= BRANCH_TURN_DEG:
                        marked.update(_turning_pieces(lanelets, pieces_of[owner[j]], from_start=at_end))
    return marked


def _turning_pieces(lanelets: tuple[MapLanelet, ...], pieces: list[int], from_start: bool) -> list[int]:
    """A branch's pieces from the fork (``from_start``) or back from the merge, up to the first one
    whose far end points within ``SETTLED_DEG`` of the branch's far end: a turn drawn on into
    its exit lane (or back from its entry lane) is junction only while it turns."""
    ordered = pieces if from_start else pieces[::-1]
    final = _direction_deg(lanelets[ordered[-1]].centre_m, at_end=from_start)
    taken = []
    for k in ordered:
        taken.append(k)
        if _turn_deg(_direction_deg(lanelets[k].centre_m, at_end=from_start), final) <= SETTLED_DEG:
            break
    return taken


class _Components:
    """Union-find over a set of lanelet indices: join pairs, then read the groups."""

    def __init__(self, members: set[int]) -> None:
        self.parent = {i: i for i in members}

    def find(self, i: int) -> int:
        """The representative of ``i``'s group (paths halved on the way)."""
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return i

    def join(self, a: int, b: int) -> None:
        """Put ``a`` and ``b`` in one group."""
        self.parent[self.find(a)] = self.find(b)

    def join_successors(self, successors: list[list[int]]) -> None:
        """Join every member with the members that continue it."""
        for i in self.parent:
            for j in successors[i]:
                if j in self.parent:
                    self.join(i, j)

    def groups(self) -> list[list[int]]:
        """The groups as sorted lists, in the order of their smallest member."""
        groups: dict[int, list[int]] = {}
        for i in sorted(self.parent):
            groups.setdefault(self.find(i), []).append(i)
        return list(groups.values())


def _clusters(members: set[int], lanelets: tuple[MapLanelet, ...], successors: list[list[int]], distance_m: float) -> list[set[int]]:
    """Members joined by succession or by areas within ``distance_m`` of each other."""
    components = _Components(members)
    components.join_successors(successors)
    ordered = sorted(members)
    if ordered:
        polygons = [lanelets[i].polygon for i in ordered]
        tree = shapely.STRtree(polygons)
        for a, b in tree.query(polygons, predicate="dwithin", distance=distance_m).T:
            components.join(ordered[a], ordered[b])
    return [set(group) for group in components.groups()]


def find_junctions(lanelets: tuple[MapLanelet, ...], successors: list[list[int]], owner: list[int] | None = None) -> list[Junction]:
    """Every junction of the map (rings first, then the rest by position), each with its area.

    ``owner``: where ``lanelets`` are pieces (``split_lanelets``), the lanelet each is of."""
    owner = list(range(len(lanelets))) if owner is None else owner
    predecessors = _predecessors(successors)
    rings = _rings(lanelets, successors)
    on_ring = set().union(*rings) if rings else set()
    seeds = _crossing(lanelets, successors, on_ring) | _parting_branches(lanelets, successors, predecessors, on_ring, owner)
    groups = [*rings, *_clusters(seeds, lanelets, successors, JUNCTION_JOIN_M)]
    # Seeds beside a ring (a slip lane's fork at an entry) belong to the ring's junction.
    merged: list[set[int]] = []
    for group in groups:
        area = shapely.unary_union([lanelets[i].polygon for i in group])
        home = next((m for m in merged if shapely.unary_union([lanelets[i].polygon for i in m]).distance(area) <= JUNCTION_JOIN_M), None)
        if home is None:
            merged.append(set(group))
        else:
            home |= group
    taken = set().union(*merged) if merged else set()
    lines = np.array([shapely.LineString(lanelet.centre_m) for lanelet in lanelets], dtype=object)
    lengths = shapely.length(lines)
    for group in merged:
        hull = shapely.unary_union([lanelets[i].polygon for i in group]).convex_hull.buffer(HULL_MARGIN_M)
        share_inside = shapely.length(shapely.intersection(lines, hull)) / np.maximum(lengths, 1e-9)
        inside = {int(i) for i in np.flatnonzero(share_inside >= INSIDE_SHARE)} - taken
        group |= inside
        taken |= inside
    junctions = []
    for group in merged:
        outside_links = {j for i in group for j in (*successors[i], *predecessors[i]) if j not in group}
        junctions.append(
            Junction(
                members=frozenset(group),
                ring=any(group >= ring for ring in rings),
                area=shapely.unary_union([lanelets[i].polygon for i in group]),
                connections=len(outside_links),
            )
        )
    return junctions


def junction_lanelets(lanelets: tuple[MapLanelet, ...], successors: list[list[int]]) -> set[int]:
    """The lanelets (indices) of every junction of the map."""
    return {i for junction in find_junctions(lanelets, successors) for i in junction.members}


def _main_junction(junctions: list[Junction], traffic_xy: np.ndarray | None) -> tuple[int, str, list[int] | None]:
    """The location's junction (index), the rule that chose it, and each junction's traffic."""
    if len(junctions) == 1:
        return 0, "the map's only junction", None
    if traffic_xy is not None and len(traffic_xy):
        counts = [int(shapely.contains_xy(j.area.buffer(TRAFFIC_MARGIN_M), traffic_xy[:, 0], traffic_xy[:, 1]).sum()) for j in junctions]
        if max(counts) > 0:
            best = int(np.argmax(counts))
            return best, f"the one most traffic crosses ({counts[best]:,} vehicle positions, of {len(junctions)} junctions)", counts
    rings = [i for i, junction in enumerate(junctions) if junction.ring]
    if rings:
        best = max(rings, key=lambda i: junctions[i].area.area)
        return best, f"the map's roundabout (of {len(junctions)} junctions; no traffic was given)", None
    best = max(range(len(junctions)), key=lambda i: (junctions[i].connections, junctions[i].area.area))
    return best, f"the one with the most lanes into and out of it (of {len(junctions)} junctions; no traffic was given)", None


def _connected(start: set[int], links: list[list[int]], blocked: set[int]) -> set[int]:
    """Every lanelet reached from ``start`` along ``links`` without entering ``blocked``."""
    seen = {i for i in start if i not in blocked}
    queue = deque(seen)
    while queue:
        i = queue.popleft()
        for j in links[i]:
            if j not in blocked and j not in seen:
                seen.add(j)
                queue.append(j)
    return seen


def _side_by_side(lanelets: tuple[MapLanelet, ...]) -> list[list[int]]:
    """For each lanelet, the lanelets sharing a bound with it in about its direction (a lane added
    beside a lane has no predecessor, yet is part of the same arm)."""
    by_bound: dict[int, list[int]] = {}
    for i, lanelet in enumerate(lanelets):
        for bound in (lanelet.left_id, lanelet.right_id):
            by_bound.setdefault(bound, []).append(i)
    directions = [_mean_direction_deg([lanelet]) for lanelet in lanelets]
    beside: list[list[int]] = [[] for _ in lanelets]
    for sharing in by_bound.values():
        for a in sharing:
            beside[a] += [b for b in sharing if b != a and _turn_deg(directions[a], directions[b]) <= JOIN_MAX_TURN_DEG]
    return beside


def _groups(members: set[int], lanelets: tuple[MapLanelet, ...], successors: list[list[int]]) -> list[list[int]]:
    """Members joined by succession or by a shared bound (lanes side by side), as sorted lists."""
    components = _Components(members)
    components.join_successors(successors)
    by_bound: dict[int, list[int]] = {}
    for i in members:
        for bound in (lanelets[i].left_id, lanelets[i].right_id):
            by_bound.setdefault(bound, []).append(i)
    for sharing in by_bound.values():
        for other in sharing[1:]:
            components.join(sharing[0], other)
    # Lanes drawn side by side without a shared way still touch: join lanelets whose areas meet.
    ordered = sorted(members)
    if ordered:
        polygons = [lanelets[i].polygon.buffer(0.1) for i in ordered]
        tree = shapely.STRtree(polygons)
        for a, b in tree.query(polygons, predicate="intersects").T:
            first, second = lanelets[ordered[a]], lanelets[ordered[b]]
            if _turn_deg(_mean_direction_deg([first]), _mean_direction_deg([second])) <= JOIN_MAX_TURN_DEG:
                components.join(ordered[a], ordered[b])
    return components.groups()


def _mean_direction_deg(lanelets: list[MapLanelet]) -> float:
    """Length-weighted circular mean direction of the lanelets' centreline segments."""
    vectors = np.concatenate([np.diff(lanelet.centre_m, axis=0) for lanelet in lanelets])
    total = vectors.sum(axis=0)
    return math.degrees(math.atan2(total[1], total[0])) % 360.0


def _segments(lanelets: list[MapLanelet]) -> tuple[np.ndarray, np.ndarray]:
    """Every centreline segment of the lanelets: vectors (S, 2) and midpoints (S, 2), zero-length ones left out."""
    vectors = np.concatenate([np.diff(lanelet.centre_m, axis=0) for lanelet in lanelets])
    middles = np.concatenate([(lanelet.centre_m[1:] + lanelet.centre_m[:-1]) / 2 for lanelet in lanelets])
    keep = np.linalg.norm(vectors, axis=1) > 1e-6
    return vectors[keep], middles[keep]


def _near_junction(vectors: np.ndarray, middles: np.ndarray, junction_area: Any) -> np.ndarray:
    """Which segments (S,) lie ``HEADING_WINDOW_M`` from the junction's area: the nearest ones
    where the arm is shorter than the window's start, all of them where nothing is that near."""
    distance = shapely.distance(shapely.points(middles), junction_area)
    near, far = HEADING_WINDOW_M
    window = (distance >= near) & (distance <= far)
    if not window.any() and len(distance):
        window = distance <= float(distance.min()) + (far - near)
    return np.asarray(window)


def _region_polygon(lanelets: list[MapLanelet], cut: Any) -> shapely.Polygon:
    """The lanelets' union widened by ``LANE_MARGIN_M``, less the junctions' area ``cut``; one polygon."""
    union = shapely.unary_union([lanelet.polygon for lanelet in lanelets]).buffer(LANE_MARGIN_M, join_style="mitre")
    if not isinstance(union, shapely.Polygon):
        union = union.convex_hull  # parts that do not touch: one region still covers them all
    clipped = union.difference(cut) if cut is not None else union
    if not isinstance(clipped, shapely.Polygon):
        parts = [part for part in getattr(clipped, "geoms", []) if isinstance(part, shapely.Polygon)]
        clipped = max(parts, key=lambda part: part.area) if parts else union
    polygon = shapely.Polygon(clipped.exterior).simplify(SIMPLIFY_TOLERANCE_M)
    tolerance = SIMPLIFY_TOLERANCE_M
    while len(polygon.exterior.coords) - 1 > MAX_POLYGON_VERTICES:
        tolerance *= 2
        polygon = shapely.Polygon(clipped.exterior).simplify(tolerance)
    return polygon


def _region(
    group: list[int], lanelets: tuple[MapLanelet, ...], inbound: bool, junction: Junction, cut: Any, heading_margin_deg: float
) -> ArmRegion:
    chosen = [lanelets[i] for i in group]
    vectors, middles = _segments(chosen)
    window = _near_junction(vectors, middles, junction.area)
    total = vectors[window].sum(axis=0)
    middle = math.degrees(math.atan2(total[1], total[0])) % 360.0
    directions = np.degrees(np.arctan2(vectors[:, 1], vectors[:, 0]))
    half = min(float(np.abs(wrap_deg_signed(directions - middle)).max(initial=0.0)) + heading_margin_deg, MAX_HEADING_HALF_WIDTH_DEG)
    lengths = np.linalg.norm(vectors[window], axis=1)
    where = (middles[window] * lengths[:, None]).sum(axis=0) / lengths.sum() - junction.centre_m
    return ArmRegion(
        inbound=inbound,
        lanelet_ids=tuple(dict.fromkeys(lanelet.id for lanelet in chosen)),
        polygon=_region_polygon(chosen, cut),
        heading=HeadingRange(round((middle - half) % 360.0, 3), round((middle + half) % 360.0, 3)),
        bearing_deg=math.degrees(math.atan2(where[1], where[0])) % 360.0,
        pieces=frozenset(group),
    )


def _junction_regions(
    index: int,
    junctions: list[Junction],
    pieces: tuple[MapLanelet, ...],
    successors: list[list[int]],
    undirected: list[list[int]],
    blocked: set[int],
    cut: Any,
    heading_margin_deg: float,
) -> tuple[set[int], list[ArmRegion]]:
    """A junction's arm pieces (reached from it without entering ``blocked``) and their regions."""
    junction = junctions[index]
    arms = _connected({j for i in junction.members for j in undirected[i]}, undirected, blocked)
    centre = junction.centre_m
    inbound = {i for i in arms if np.linalg.norm(pieces[i].centre_m[-1] - centre) < np.linalg.norm(pieces[i].centre_m[0] - centre)}
    regions = [
        replace(_region(group, pieces, is_in, junction, cut, heading_margin_deg), junction=index)
        for is_in, members in ((True, inbound), (False, arms - inbound))
        for group in _groups(members, pieces, successors)
    ]
    return arms, regions


def _through(start: frozenset[int], successors: list[list[int]], box: frozenset[int]) -> set[int]:
    """The pieces outside ``box`` first reached from ``start`` going forward through ``box``."""
    seen: set[int] = set()
    reached: set[int] = set()
    queue = deque(j for i in start for j in successors[i] if j in box)
    while queue:
        i = queue.popleft()
        if i in seen:
            continue
        seen.add(i)
        for j in successors[i]:
            if j in box:
                queue.append(j)
            else:
                reached.add(j)
    return reached


def _maneuver(entry: ArmRegion, exit_: ArmRegion) -> str:
    """The contract's maneuver of two regions' mid headings."""
    return maneuver_from_turn(float(wrap_deg_signed(exit_.heading.mid_deg - entry.heading.mid_deg)))


def _side_transitions(
    regions: list[ArmRegion], side: list[ArmRegion], junctions: list[Junction], successors: list[list[int]]
) -> list[tuple[ArmRegion, ArmRegion, str]]:
    """The maneuver at the location's junction of every (entry, exit) pair a vehicle crossing a
    side junction too can make: a side entry is the main entry it leads into through its junction,
    a side exit the main exit that leads into it. Pairs of one side junction keep their geometry."""

    def fed(region: ArmRegion, candidates: list[ArmRegion], forward: bool) -> ArmRegion | None:
        box = junctions[region.junction].members
        if forward:  # the side entry leads, through its box, into one main entry
            hits = [c for c in candidates if c.pieces & _through(region.pieces, successors, box)]
        else:  # one main exit leads, through the side box, into this side exit
            hits = [c for c in candidates if region.pieces & _through(c.pieces, successors, box)]
        return hits[0] if len(hits) == 1 else None

    main_in = [r for r in regions if r.inbound]
    main_out = [r for r in regions if not r.inbound]
    as_main: dict[int, ArmRegion] = {}
    for k, region in enumerate(side):
        found = fed(region, main_in, forward=True) if region.inbound else fed(region, main_out, forward=False)
        if found is not None:
            as_main[k] = found
    transitions = []
    entries = [(r, r) for r in main_in] + [(side[k], as_main[k]) for k in as_main if side[k].inbound]
    exits = [(r, r) for r in main_out] + [(side[k], as_main[k]) for k in as_main if not side[k].inbound]
    for entry, main_entry in entries:
        for exit_, main_exit in exits:
            if entry is main_entry and exit_ is main_exit:
                continue  # both the location's own: the geometry says it
            if entry is not main_entry and exit_ is not main_exit and entry.junction == exit_.junction:
                continue  # in and out of one side junction, never through the location's
            transitions.append((entry, exit_, _maneuver(main_entry, main_exit)))
    return transitions


def analyse_map(
    lanelet_map: LaneletMap, heading_margin_deg: float = HEADING_MARGIN_DEG, traffic_xy: np.ndarray | None = None
) -> MapAnalysis:
    """The map's junctions, the location's one, and its entry and exit regions; MapError without a junction.

    ``traffic_xy`` (N, 2): positions of the recording's vehicles, which choose the junction where
    the map has several.
    """
    usable = tuple(lanelet for lanelet in lanelet_map.vehicle_lanelets if len(lanelet.centre_m) >= 2 and lanelet.length_m > 0)
    name = lanelet_map.path.name
    if not usable:
        raise MapError(f"{name}: no lanelet for vehicles (every lanelet is a crosswalk, walkway or the like).")
    successors = successor_graph(usable, lanelet_map.routed_successors)
    pieces, successors, owner = split_lanelets(usable, successors)
    junctions = find_junctions(pieces, successors, owner)
    if not junctions:
        raise MapError(f"{name}: no junction found (no lanelets merge, diverge or cross; expected an intersection or roundabout).")
    main, rule, traffic_counts = _main_junction(junctions, traffic_xy)
    junction = junctions[main]
    predecessors = _predecessors(successors)
    in_junctions = {i for j in junctions for i in j.members}
    beside = _side_by_side(pieces)
    undirected = [sorted({*successors[i], *predecessors[i], *beside[i]}) for i in range(len(pieces))]
    cut = shapely.unary_union([j.area for j in junctions])
    arms, regions = _junction_regions(main, junctions, pieces, successors, undirected, in_junctions, cut, heading_margin_deg)
    if not any(region.inbound for region in regions) or all(region.inbound for region in regions):
        raise MapError(f"{name}: the lanes around the junction found no entry and exit (expected lanelets that lead into and out of it).")
    # The junctions at the ends of its arms label the vehicles that cross only them; their arms
    # shared with the location's junction stay its regions.
    side_regions: list[ArmRegion] = []
    side_arms: set[int] = set()
    for k, other in enumerate(junctions):
        if k != main and any(j in arms for i in other.members for j in undirected[i]):
            found, made = _junction_regions(
                k, junctions, pieces, successors, undirected, in_junctions | arms | side_arms, cut, heading_margin_deg
            )
            side_arms |= found
            side_regions += made
    transitions = _side_transitions(regions, side_regions, junctions, successors)
    # A lanelet of the map is in a region when any piece of it is; else it is left out for where its pieces are.
    in_region = {owner[i] for i in arms | side_arms}
    in_main = {owner[i] for i in junction.members} - in_region
    in_other = {owner[i] for i in in_junctions} - in_region - in_main
    left_out = {
        "junction": len(in_main),
        "other_junction": len(in_other),
        "not_connected": len(usable) - len(in_region) - len(in_main) - len(in_other),
        "not_for_vehicles": len(lanelet_map.lanelets) - len(lanelet_map.vehicle_lanelets),
        "degenerate": len(lanelet_map.vehicle_lanelets) - len(usable),
    }
    source = "lanelet2 routing graph + geometric join" if lanelet_map.routed_successors is not None else "geometric join"
    return MapAnalysis(
        regions,
        side_regions,
        transitions,
        junctions,
        main,
        rule,
        left_out,
        source,
        traffic_counts,
        len({owner[i] for i in junction.members}),
    )


def describe_from_map(facts: Mapping[str, Any]) -> list[str]:
    """What a roadmap's ``fromMap`` record says, for people: the junction taken and why, the other
    junctions, the lanelets left out by reason. Empty for a record of the first method (no such facts)."""
    junction = facts.get("junction")
    if not isinstance(junction, Mapping):
        return []
    others = junction.get("others") or []
    lines = [
        f"Junction: {junction.get('kind', '?')} of {junction.get('lanelets', '?')} lanelets, {junction.get('rule', '?')}."
        + (f" {len(others)} other junction(s) end the arms they lie on." if others else "")
    ]
    labelled = [other for other in others if isinstance(other, Mapping) and other.get("regions")]
    if labelled:
        lines.append(
            f"{', '.join(str(other.get('name')) for other in labelled)}: their own arms are regions (J2_N_in, ...); "
            "a vehicle that crosses one and the location's junction is labelled at the location's (the transitions say so)."
        )
    left_out = facts.get("leftOut") or {}
    parts = [f"{count} {LEFT_OUT_REASONS.get(reason, reason)}" for reason, count in left_out.items() if count]
    lines.append("Lanelets in no region: " + ("; ".join(parts) if parts else "none") + ".")
    return lines


def compass_name(angle_deg: float) -> str:
    """The 8-point compass name of a direction (counter-clockwise from east, y up)."""
    return COMPASS[int(((angle_deg % 360.0) + 22.5) // 45.0) % 8]


def _arms(regions: list[ArmRegion]) -> list[tuple[float, list[ArmRegion]]]:
    """Regions grouped into arms by bearing (neighbours closer than ``ARM_GAP_DEG``), each with its
    mean bearing, in bearing order from east counter-clockwise."""
    ordered = sorted(regions, key=lambda region: region.bearing_deg)
    if not ordered:
        return []
    bearings = np.array([region.bearing_deg for region in ordered])
    gaps = np.diff(np.concatenate([bearings, [bearings[0] + 360.0]]))
    # Start after the widest gap, so an arm across 0 degrees is not cut in two.
    first = (int(np.argmax(gaps)) + 1) % len(ordered)
    rolled = ordered[first:] + ordered[:first]
    rolled_gaps = np.roll(gaps, -first)
    arms: list[list[ArmRegion]] = [[rolled[0]]]
    for region, gap in zip(rolled[1:], rolled_gaps[:-1], strict=True):
        if gap < ARM_GAP_DEG:
            arms[-1].append(region)
        else:
            arms.append([region])
    result = []
    for members in arms:
        vector = np.sum([[math.cos(math.radians(r.bearing_deg)), math.sin(math.radians(r.bearing_deg))] for r in members], axis=0)
        result.append((math.degrees(math.atan2(vector[1], vector[0])) % 360.0, members))
    # By the bearing to the whole degree, so an arm a hair below east still comes first.
    return sorted(result, key=lambda arm: round(arm[0]) % 360)


def roadmap_from_map(
    lanelet_map: LaneletMap, location_id: int, *, heading_margin_deg: float = HEADING_MARGIN_DEG, traffic_xy: np.ndarray | None = None
) -> Roadmap:
    """An ``intent-roadmap/1`` roadmap of the location junction's entry and exit regions (its box left out).

    Each road keeps the ids and tags of the lanelets it was made of (``lanelets``), unknown tags
    included, so nothing in the map is lost on the way to the Roads page. ``fromMap`` says which
    junction was taken and why, and which lanelets were left out.
    """
    analysis = analyse_map(lanelet_map, heading_margin_deg, traffic_xy)
    tags = {lanelet.id: lanelet.tags for lanelet in lanelet_map.lanelets}
    others = [k for k in range(len(analysis.junctions)) if k != analysis.main]
    names: dict[int, str] = {}
    roads = []
    # The location's regions first, then each other junction's, prefixed J2, J3, ... as listed.
    for junction, prefix in ((analysis.main, ""), *((k, f"J{n + 2}_") for n, k in enumerate(others))):
        used: dict[str, int] = {}
        for bearing, members in _arms([r for r in (*analysis.regions, *analysis.side_regions) if r.junction == junction]):
            for region in sorted(members, key=lambda r: (not r.inbound, r.bearing_deg)):
                base = f"{prefix}{compass_name(bearing)}_{'in' if region.inbound else 'out'}"
                used[base] = used.get(base, 0) + 1
                names[id(region)] = road_id = base if used[base] == 1 else f"{base}{used[base]}"
                coords = np.asarray(region.polygon.exterior.coords)[:-1]
                extra: dict[str, Any] = {"lanelets": [{"id": i, "tags": dict(tags.get(i, {}))} for i in region.lanelet_ids]}
                roads.append(
                    Road(
                        id=road_id,
                        polygon=tuple((round(float(x), 3), round(float(y), 3)) for x, y in coords),
                        heading=region.heading,
                        extra=extra,
                    )
                )
    transitions = [
        Transition(names[id(entry)], names[id(exit_)], maneuver, extra={"why": "crosses another junction: the maneuver at the location's"})
        for entry, exit_, maneuver in analysis.transitions
    ]
    centre = analysis.junction.centre_m
    return Roadmap(
        location_id=location_id,
        roads=roads,
        transitions=transitions,
        extra={
            "name": f"From {lanelet_map.path.name}",
            "fromMap": {
                "file": lanelet_map.path.name,
                "method": METHOD,
                "projection": lanelet_map.projection.describe(),
                "successors": analysis.successor_source,
                "headingMarginDeg": heading_margin_deg,
                "headingWindowM": list(HEADING_WINDOW_M),
                "maxHeadingWidthDeg": 2 * MAX_HEADING_HALF_WIDTH_DEG,
                "laneMarginM": LANE_MARGIN_M,
                "junctionCentre": [round(float(centre[0]), 3), round(float(centre[1]), 3)],
                "junction": {
                    "rule": analysis.rule,
                    "kind": "roundabout" if analysis.junction.ring else "intersection",
                    "lanelets": analysis.junction_lanelets,
                    "junctions": len(analysis.junctions),
                    "others": [
                        {
                            "name": f"J{n + 2}",
                            "centre": [round(float(c), 3) for c in analysis.junctions[k].centre_m],
                            "kind": "roundabout" if analysis.junctions[k].ring else "intersection",
                            "regions": sum(1 for r in analysis.side_regions if r.junction == k),
                        }
                        for n, k in enumerate(others)
                    ],
                },
                "leftOut": analysis.left_out,
            },
        },
    )
