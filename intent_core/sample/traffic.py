"""Traffic simulation for the generated sample recordings.

Vehicles follow their path with the Intelligent Driver Model: they keep their distance to the
vehicle ahead on the same lane, slow down for curves (a speed profile bounded by a lateral
acceleration, with a braking look-ahead), and some stop at the line to yield for a while.
Lateral wander is a slow sinusoid along the path, so a stopped car does not drift.

Inside the junction vehicles yield by gap acceptance: a vehicle may enter (commit) only when no
vehicle on a conflicting route is in the junction and no conflicting vehicle of higher priority
reaches its line within GAP_ACCEPT_S. Priority: the major road's straight and right traffic, then
its left turns (they wait for oncoming traffic), then the minor arms. Routes conflict where their
paths through the junction come closer than CONFLICT_DISTANCE_M, or where they join one exit.
At a roundabout everyone gives way to the ring: a vehicle joins only when no circulating vehicle
reaches its joining point less than RING_GAP_S after it would, and on the ring every route shares
one lane, so vehicles follow each other round it whichever arm they came from.

The simulation steps all agents at once, vectorised; its loop is over time steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from intent_core.data.agents import AgentType
from intent_core.sample.geometry import Arm, Location, Path, polyline_path, unit, vehicle_path

IDM_TIME_HEADWAY_S: Final[float] = 1.2
IDM_MIN_GAP_M: Final[float] = 2.0
IDM_COMFORT_DECEL_MPS2: Final[float] = 2.0
PROFILE_BRAKING_DECEL_MPS2: Final[float] = 1.4
MAX_DECEL_MPS2: Final[float] = 7.0
STOPPED_SPEED_MPS: Final[float] = 0.3
WARMUP_S: Final[float] = 40.0
TURN_BIAS_RAMP_M: Final[float] = 35.0
NO_LANE: Final[int] = -1
GAP_ACCEPT_S: Final[float] = 4.0
"""A conflicting vehicle of higher priority this close to its line (in time) is waited for."""
CONFLICT_DISTANCE_M: Final[float] = 3.2
"""Paths closer than this in the junction conflict (lane centres of opposite lanes are 3.5 m apart)."""
JUNCTION_CLEAR_M: Final[float] = 2.0
"""A committed vehicle holds its conflicts until its rear is this far past the junction."""
SPAWN_MIN_ROOM_M: Final[float] = 8.0
COMMIT_MARGIN_M: Final[float] = 2.0
"""Added to the comfortable stopping distance: closer than that to its line, a vehicle is committed."""
RING_LANE: Final[int] = 2000
"""The lane key of every vehicle circulating on a roundabout's ring."""
RING_MERGE_VISIBLE_M: Final[float] = 8.0
"""Circulating traffic sees a committed vehicle this far before it joins the ring."""
RING_GAP_S: Final[float] = 3.0
"""At a roundabout a vehicle joins the ring only when no circulating vehicle is within this time of
its joining point (or still on it)."""
PRIORITY_MAJOR: Final[int] = 3
PRIORITY_MAJOR_LEFT: Final[int] = 2
PRIORITY_MINOR_RIGHT: Final[int] = 1
PRIORITY_MINOR: Final[int] = 0


@dataclass
class AgentPlan:
    """Everything the simulation needs to move one agent, plus the truth it will be scored on."""

    agent_class: str
    path: Path
    length_m: float
    width_m: float
    spawn_time_s: float
    cruise_mps: float
    lateral_accel_mps2: float
    accel_mps2: float
    stop_at_line: bool = False
    dwell_s: float = 0.0
    entry_lane: int = NO_LANE
    exit_lane: int = NO_LANE
    wander_amplitude_m: float = 0.0
    wander_wavelength_m: float = 80.0
    wander_phase_rad: float = 0.0
    turn_bias_m: float = 0.0
    """Drivers about to turn edge towards the turn side of their lane (+ right, - left)."""
    entry_arm: str = ""
    exit_arm: str = ""
    maneuver: str = ""
    priority: int = PRIORITY_MAJOR
    speed_profile_mps: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        curvature = np.abs(self.path.curvature_per_m)
        limit = np.minimum(self.cruise_mps, np.sqrt(self.lateral_accel_mps2 / np.maximum(curvature, 1e-6)))
        # Brake in time: v(s)^2 <= min over s' >= s of v_lim(s')^2 + 2 b (s' - s).
        arc = self.path.arc_m
        reach = limit**2 + 2 * PROFILE_BRAKING_DECEL_MPS2 * arc
        ahead_min = np.minimum.accumulate(reach[::-1])[::-1]
        self.speed_profile_mps = np.sqrt(np.maximum(ahead_min - 2 * PROFILE_BRAKING_DECEL_MPS2 * arc, 0.25))

    def offset_m(self, arc_m: np.ndarray) -> np.ndarray:
        """Lateral offset to the right of the path (m) at arc lengths ``arc_m``."""
        wander = self.wander_amplitude_m * np.sin(2 * math.pi * arc_m / self.wander_wavelength_m + self.wander_phase_rad)
        if self.turn_bias_m == 0.0:
            return wander
        stop, junction = self.path.entry_end_m, max(self.path.exit_start_m - self.path.entry_end_m, 1.0)
        # Ramp in over the last TURN_BIAS_RAMP_M before the stop line, fade out through the junction.
        ramp = np.where(
            arc_m <= stop,
            np.clip((arc_m - (stop - TURN_BIAS_RAMP_M)) / TURN_BIAS_RAMP_M, 0.0, 1.0),
            np.clip(1.0 - (arc_m - stop) / junction, 0.0, 1.0),
        )
        return wander + self.turn_bias_m * ramp

    def pose(self, arc_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (N, 2) and heading in degrees (N,) at arc lengths (N,), wander included."""
        point, _, right = self.path.at(arc_m)
        position = point + self.offset_m(arc_m)[:, None] * right
        # Heading from the displaced path itself, so it agrees with the direction of motion.
        step = 0.05
        ahead, _, right_ahead = self.path.at(arc_m + step)
        behind, _, right_behind = self.path.at(arc_m - step)
        ahead = ahead + self.offset_m(arc_m + step)[:, None] * right_ahead
        behind = behind + self.offset_m(arc_m - step)[:, None] * right_behind
        delta = ahead - behind
        heading = np.degrees(np.arctan2(delta[:, 1], delta[:, 0])) % 360.0
        return position, heading


@dataclass
class SimulationResult:
    """Arc length of every active agent at every step, one entry per (step, agent) pair while the
    agent is in the scene, in step order (agents ascending within a step). Shapes: ``step``,
    ``agent`` and ``arc_m`` (R,): linear in the rows written, where a (steps x agents) history
    grew with the square of the duration (11 GB for a 4M-row recording)."""

    times_s: np.ndarray
    step: np.ndarray
    agent: np.ndarray
    arc_m: np.ndarray
    waited_s: np.ndarray
    """Longest time each agent stood still, shape (A,)."""


def _junction_points(path: Path) -> np.ndarray:
    """A path's points from its stop line to a little past the junction, shape (P, 2)."""
    arc = path.arc_m
    inside = (arc >= path.entry_end_m) & (arc <= path.exit_start_m + 2.0)
    return path.points_m[inside]


def _routes(plans: list[AgentPlan]) -> tuple[list[tuple[int, int]], np.ndarray, dict[tuple[int, int], Path]]:
    """The distinct (entry lane, exit lane) routes of the laned agents, each agent's index into them
    (A,) (-1 without a lane), and each route's path."""
    routes = [(p.entry_lane, p.exit_lane) if p.entry_lane != NO_LANE else None for p in plans]
    unique = sorted({route for route in routes if route is not None})
    path_of = {route: next(p.path for p, r in zip(plans, routes, strict=True) if r == route) for route in unique}
    index = np.array([unique.index(route) if route is not None else -1 for route in routes], dtype=np.int64)
    return unique, index, path_of


def route_conflicts(plans: list[AgentPlan]) -> np.ndarray:
    """Which agents' routes conflict in the junction, shape (A, A) boolean.

    Agents without lanes (pedestrians, bicycles) conflict with nobody; routes from the same entry
    lane never conflict (car following keeps them apart).
    """
    count = len(plans)
    unique, index, path_of = _routes(plans)
    points = {route: _junction_points(path_of[route]) for route in unique}
    route_conflict = np.zeros((len(unique), len(unique)), dtype=bool)
    for i, first in enumerate(unique):
        for j, second in enumerate(unique):
            if j <= i or first[0] == second[0]:
                continue
            a, b = points[first], points[second]
            near = len(a) and len(b) and float(np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2))) < CONFLICT_DISTANCE_M
            route_conflict[i, j] = route_conflict[j, i] = bool(near) or first[1] == second[1]
    conflicts = np.zeros((count, count), dtype=bool)
    laned = np.flatnonzero(index >= 0)
    conflicts[np.ix_(laned, laned)] = route_conflict[np.ix_(index[laned], index[laned])]
    return conflicts


def ring_merge_arcs(plans: list[AgentPlan]) -> np.ndarray | None:
    """Where each agent's path passes each other agent's joining point on a roundabout's ring:
    ``[i, j]`` is the arc length on j's path nearest i's joining point, NaN where j's path does not
    come within CONFLICT_DISTANCE_M of it; shape (A, A). None where no path joins a ring."""
    if not any(math.isfinite(p.path.ring_join_m) for p in plans):
        return None
    unique, index, path_of = _routes(plans)
    merge = np.full((len(unique), len(unique)), np.nan)
    for i, joining in enumerate(unique):
        join_point, _, _ = path_of[joining].at(np.array([path_of[joining].ring_join_m]))
        for j, passing in enumerate(unique):
            if passing[0] == joining[0]:
                continue  # the same entry lane: car following keeps them apart
            path = path_of[passing]
            inside = (path.arc_m >= path.entry_end_m) & (path.arc_m <= path.exit_start_m)
            distance = np.linalg.norm(path.points_m[inside] - join_point, axis=1)
            if distance.size and float(distance.min()) < CONFLICT_DISTANCE_M:
                merge[i, j] = float(path.arc_m[inside][np.argmin(distance)])
    arcs = np.full((len(plans), len(plans)), np.nan)
    laned = np.flatnonzero(index >= 0)
    arcs[np.ix_(laned, laned)] = merge[np.ix_(index[laned], index[laned])]
    return arcs


def simulate(plans: list[AgentPlan], start_s: float, end_s: float, dt_s: float) -> SimulationResult:
    """Step all agents from ``start_s`` to ``end_s`` (exclusive)."""
    count = len(plans)
    times = start_s + dt_s * np.arange(int(round((end_s - start_s) / dt_s)))
    step_history: list[np.ndarray] = []
    agent_history: list[np.ndarray] = []
    arc_history: list[np.ndarray] = []

    spawn = np.array([p.spawn_time_s for p in plans])
    length = np.array([p.length_m for p in plans])
    path_length = np.array([p.path.length_m for p in plans])
    accel = np.array([p.accel_mps2 for p in plans])
    entry_lane = np.array([p.entry_lane for p in plans])
    exit_lane = np.array([p.exit_lane for p in plans])
    entry_end = np.array([p.path.entry_end_m for p in plans])
    exit_start = np.array([p.path.exit_start_m for p in plans])
    ring_join = np.array([p.path.ring_join_m for p in plans])
    ring_leave = np.array([p.path.ring_leave_m for p in plans])
    ring_origin = np.array([p.path.ring_origin_m for p in plans])
    ring_length = np.array([p.path.ring_length_m for p in plans])
    # At a roundabout the curve off the ring already belongs to the exit lane (its coordinate
    # negative there): every route to one exit leaves the ring along the same curve.
    exit_from = np.where(np.isfinite(ring_leave), ring_leave, exit_start)
    has_ring = bool(np.isfinite(ring_join).any())
    must_stop = np.array([p.stop_at_line for p in plans])
    dwell = np.array([p.dwell_s for p in plans])
    cruise = np.array([p.cruise_mps for p in plans])
    priority = np.array([p.priority for p in plans], dtype=np.int64)
    conflicts = route_conflicts(plans)
    merge_arcs = ring_merge_arcs(plans)
    laned = entry_lane != NO_LANE
    # Speed profiles on a common uniform arc grid, so the step can look them up without a loop.
    grid_step_m = 0.25
    grid_size = int(path_length.max(initial=0.0) / grid_step_m) + 2
    grid = np.arange(grid_size) * grid_step_m
    profiles = np.stack([np.interp(grid, p.path.arc_m, p.speed_profile_mps) for p in plans]) if plans else np.zeros((0, grid_size))

    arc = np.zeros(count)
    speed = np.zeros(count)
    active = np.zeros(count, dtype=bool)
    spawned = np.zeros(count, dtype=bool)
    finished = np.zeros(count, dtype=bool)
    released = ~must_stop
    committed = ~laned  # agents without lanes never wait for the junction
    stopped_for = np.zeros(count)
    waited = np.zeros(count)
    order = np.argsort(spawn, kind="stable")

    for step, now in enumerate(times):
        # Spawn whoever is due, one per lane per step, and only when the lane entrance is clear.
        due = order[(spawn[order] <= now) & ~spawned[order]]
        # Only the first due agent of each lane can enter this step (the lane is then taken or
        # blocked for the rest of the step): skipping the queue behind it keeps a saturated lane,
        # whose queue grows with the recording's length, from costing a loop over all of it.
        due_lanes = entry_lane[due]
        queued = due_lanes != NO_LANE
        first_of_lane = np.zeros(len(due), dtype=bool)
        first_of_lane[np.flatnonzero(queued)[np.unique(due_lanes[queued], return_index=True)[1]]] = True
        due = due[~queued | first_of_lane]
        blocked_lanes: set[int] = set()
        for index in due:
            lane = entry_lane[index]
            entry_speed = min(cruise[index], plans[index].speed_profile_mps[0])
            if lane != NO_LANE:
                if lane in blocked_lanes:
                    continue
                same_lane = active & (entry_lane == lane) & (arc < entry_end + 2.0)
                room = float(np.min(arc[same_lane] - (length[same_lane] + length[index]) / 2, initial=np.inf))
                if room < SPAWN_MIN_ROOM_M:
                    blocked_lanes.add(lane)
                    continue
                blocked_lanes.add(lane)
                # A queue that reaches the edge of the view: come in slowly enough to stop behind it.
                entry_speed = min(entry_speed, math.sqrt(2 * IDM_COMFORT_DECEL_MPS2 * max(room - IDM_MIN_GAP_M, 0.0)))
            spawned[index] = active[index] = True
            arc[index] = 0.0
            speed[index] = entry_speed

        idx = np.flatnonzero(active)
        if idx.size:
            gap = np.full(idx.size, np.inf)
            leader_speed = np.zeros(idx.size)
            # Lanes: until the junction is cleared, an agent belongs to its entry lane (coordinate:
            # arc length); afterwards to its exit lane (coordinate: distance past the lane start).
            on_exit = arc[idx] >= exit_from[idx]
            lane_key = np.where(on_exit, 1000 + exit_lane[idx], entry_lane[idx])
            laneless = (on_exit & (exit_lane[idx] == NO_LANE)) | (~on_exit & (entry_lane[idx] == NO_LANE))
            lane_key = np.where(laneless, NO_LANE, lane_key)
            coord = np.where(on_exit, arc[idx] - exit_start[idx], arc[idx])
            circulating = np.zeros(idx.size, dtype=bool)
            if has_ring:
                # On the ring every route shares one lane, its coordinate the position round it.
                # A committed vehicle about to join already counts, so that circulating traffic
                # sees it merge in ahead and slows down instead of driving into it.
                circulating = ~laneless & ~on_exit & committed[idx] & (arc[idx] >= ring_join[idx] - RING_MERGE_VISIBLE_M)
                lane_key = np.where(circulating, RING_LANE, lane_key)
                ring_coord = (ring_origin[idx] + arc[idx] - ring_join[idx]) % ring_length[idx]  # Path.ring_coordinate_m
                coord = np.where(circulating, ring_coord, coord)
            ranked = np.lexsort((coord, lane_key))
            follower, leader = ranked[:-1], ranked[1:]
            pair = (lane_key[follower] == lane_key[leader]) & (lane_key[follower] != NO_LANE)
            follower, leader = follower[pair], leader[pair]
            gap[follower] = coord[leader] - coord[follower] - (length[idx[leader]] + length[idx[follower]]) / 2
            leader_speed[follower] = speed[idx[leader]]
            lane_leader = np.full(idx.size, -1)
            lane_leader[follower] = idx[leader]
            ring_order = ranked[circulating[ranked]]
            if ring_order.size > 1:
                # The ring closes on itself: the front-most vehicle follows the rearmost, a lap ahead.
                last, first = ring_order[-1], ring_order[0]
                lap_m = ring_length[idx[last]]
                gap[last] = coord[first] + lap_m - coord[last] - (length[idx[first]] + length[idx[last]]) / 2
                leader_speed[last] = speed[idx[first]]
                lane_leader[last] = idx[first]
            # The same route is one path: a follower still in the junction keeps seeing the leader
            # that has already reached the exit lane.
            route_key = np.where(laned[idx], entry_lane[idx] * 1000 + exit_lane[idx], NO_LANE)
            if has_ring:
                # Every route from one entry drives the same curve onto the ring and round it: until
                # the curve off it, their arc lengths are one coordinate.
                route_key = np.where(laned[idx] & ~on_exit, entry_lane[idx] * 1000 + RING_LANE, route_key)
            by_route = np.lexsort((arc[idx], route_key))
            route_follower, route_leader = by_route[:-1], by_route[1:]
            same_route = (route_key[route_follower] == route_key[route_leader]) & (route_key[route_follower] != NO_LANE)
            route_follower, route_leader = route_follower[same_route], route_leader[same_route]
            route_gap = arc[idx[route_leader]] - arc[idx[route_follower]] - (length[idx[route_leader]] + length[idx[route_follower]]) / 2
            closer = route_gap < gap[route_follower]
            gap[route_follower[closer]] = route_gap[closer]
            leader_speed[route_follower[closer]] = speed[idx[route_leader[closer]]]

            v = speed[idx]
            a_max = accel[idx]
            line_gap = entry_end[idx] - arc[idx] - length[idx] / 2 - 0.3
            committed[idx[~committed[idx] & (line_gap < -0.5)]] = True  # past the line: in the junction already
            permitted = _junction_permissions(
                idx, line_gap, v, lane_leader, released, committed, priority, conflicts, arc, length, exit_start, merge_arcs, ring_join
            )

            waiting = ~released[idx] | ~permitted
            use_line = waiting & (line_gap < gap)
            gap = np.where(use_line, line_gap, gap)
            leader_speed = np.where(use_line, 0.0, leader_speed)

            desired = profiles[idx, np.minimum((arc[idx] / grid_step_m).astype(int), grid_size - 1)]
            closing = v - leader_speed
            braking_term = v * closing / (2 * np.sqrt(a_max * IDM_COMFORT_DECEL_MPS2))
            wanted_gap = IDM_MIN_GAP_M + np.maximum(0.0, v * IDM_TIME_HEADWAY_S + braking_term)
            interaction = np.where(np.isfinite(gap), (wanted_gap / np.maximum(gap, 0.1)) ** 2, 0.0)
            acceleration = a_max * (1 - (v / np.maximum(desired, 0.1)) ** 4 - interaction)
            acceleration = np.clip(acceleration, -MAX_DECEL_MPS2, a_max)
            new_speed = np.maximum(0.0, v + acceleration * dt_s)
            speed[idx] = new_speed
            arc[idx] += new_speed * dt_s

            standing = new_speed < STOPPED_SPEED_MPS
            stopped_for[idx] = np.where(standing, stopped_for[idx] + dt_s, 0.0)
            waited[idx] = np.maximum(waited[idx], stopped_for[idx])
            at_line = waiting & standing & (line_gap < 2.5)
            done_waiting = at_line & (stopped_for[idx] >= dwell[idx])
            released[idx[done_waiting | (arc[idx] > entry_end[idx])]] = True

            gone = arc[idx] >= path_length[idx]
            finished[idx[gone]] = True
            active[idx[gone]] = False

        live = np.flatnonzero(active).astype(np.int32)
        step_history.append(np.full(len(live), step, dtype=np.int32))
        agent_history.append(live)
        arc_history.append(arc[live])
    return SimulationResult(
        times_s=times,
        step=np.concatenate(step_history) if step_history else np.zeros(0, dtype=np.int32),
        agent=np.concatenate(agent_history) if agent_history else np.zeros(0, dtype=np.int32),
        arc_m=np.concatenate(arc_history) if arc_history else np.zeros(0),
        waited_s=waited,
    )


def _junction_permissions(
    idx: np.ndarray,
    line_gap: np.ndarray,
    speed: np.ndarray,
    lane_leader: np.ndarray,
    released: np.ndarray,
    committed: np.ndarray,
    priority: np.ndarray,
    conflicts: np.ndarray,
    arc: np.ndarray,
    length: np.ndarray,
    exit_start: np.ndarray,
    merge_arcs: np.ndarray | None = None,
    ring_join: np.ndarray | None = None,
) -> np.ndarray:
    """Which active vehicles may pass their line this step, shape (N,) like ``idx``.

    A vehicle at its point of no return (it could not stop comfortably any more) is committed
    (``committed`` is updated in place) and then always may; the others are decided afresh each
    step, highest priority first: not while a conflicting vehicle is committed and still in the
    junction, nor while a conflicting one of higher priority is within GAP_ACCEPT_S of its line.
    At a roundabout (``merge_arcs``, see :func:`ring_merge_arcs`) a committed vehicle holds up only
    those whose joining point (``ring_join``, arc lengths (A,)) it reaches less than RING_GAP_S after
    they would, or is still on.
    """
    permitted = committed[idx].copy()
    front = (lane_leader < 0) | committed[np.maximum(lane_leader, 0)]
    deciding = ~permitted & released[idx] & front
    if not deciding.any():
        return np.asarray(permitted)
    occupying = committed[idx] & (arc[idx] - length[idx] / 2 < exit_start[idx] + JUNCTION_CLEAR_M)
    time_to_line = np.maximum(line_gap, 0.0) / np.maximum(speed, 2.0)
    # Only who could go next counts: the front of each queue, done with its stop at the line.
    approaching = deciding & (time_to_line < GAP_ACCEPT_S)
    no_return = line_gap < speed * speed / (2 * IDM_COMFORT_DECEL_MPS2) + COMMIT_MARGIN_M
    # A strict order (priority, then who reaches the line first, then index), so two vehicles can
    # never wait for each other.
    rank = np.lexsort((-idx, -time_to_line, priority[idx]))
    position = np.empty(idx.size, dtype=np.int64)
    position[rank] = np.arange(idx.size)
    for local in np.flatnonzero(deciding)[np.argsort(-position[deciding])]:  # highest rank first
        conflicting = conflicts[idx[local], idx]
        if merge_arcs is not None and ring_join is not None:
            # Who reaches this vehicle's joining point less than RING_GAP_S after it would (NaN where a
            # path does not pass there), or is still on it.
            to_join_m = merge_arcs[idx[local], idx] - arc[idx]
            own_time_s = max(ring_join[idx[local]] - arc[idx[local]], 0.0) / max(speed[local], 2.0)
            their_time_s = (to_join_m - length[idx] / 2) / np.maximum(speed, 2.0)
            occupying = committed[idx] & (to_join_m > -(length[idx] / 2 + JUNCTION_CLEAR_M)) & (their_time_s < own_time_s + RING_GAP_S)
        if np.any(conflicting & occupying) or np.any(conflicting & approaching & (position > position[local])):
            approaching[local] = False  # it waits this step, so it does not hold up anyone below it
            continue
        permitted[local] = True
        if no_return[local]:
            committed[idx[local]] = True
            occupying[local] = True
            approaching[local] = False
    return np.asarray(permitted)


@dataclass(frozen=True)
class TrafficSettings:
    """Demand of one recording; ``scale`` multiplies every arrival rate."""

    major_rate_per_s: float = 0.105
    minor_rate_per_s: float = 0.065
    pedestrian_rate_per_s: float = 0.05
    bicycle_rate_per_s: float = 0.012
    truck_share: float = 0.1
    scale: float = 1.0
    turn_bias_scale: float = 1.0
    """How far drivers move over within their lane before a turn, as a share of the generator's
    0.25-0.6 m (left for a left turn, right for a right one): 0 drives every turn from the lane's
    centre. Only the distance changes, so a recording's vehicles, routes and speeds stay the same."""
    turn_move_share: float = 1.0
    """The share of turning drivers who move over at all; the others turn from the lane's centre.
    Who moves is drawn from a stream of its own, so at 1 a recording is the same as without it, and
    at any share its vehicles, routes and speeds stay the same."""


def _turn_probabilities(location: Location, entry: Arm) -> list[tuple[Arm, float]]:
    weights = {"straight": 0.5, "left": 0.25, "right": 0.25}
    options = [(exit_, weights.get(location.true_maneuver(entry, exit_), 0.0)) for exit_ in location.arms if exit_ is not entry]
    total = sum(weight for _, weight in options)
    return [(exit_, weight / total) for exit_, weight in options]


def _poisson_times(rng: np.random.Generator, rate_per_s: float, start_s: float, end_s: float) -> np.ndarray:
    if rate_per_s <= 0:
        return np.zeros(0)
    expected = int((end_s - start_s) * rate_per_s * 1.5) + 10
    times = start_s + np.cumsum(rng.exponential(1.0 / rate_per_s, expected))
    return times[times < end_s]


def plan_vehicles(location: Location, rng: np.random.Generator, settings: TrafficSettings, duration_s: float) -> list[AgentPlan]:
    """Arrivals, routes and speeds of the cars and trucks of one recording."""
    plans: list[AgentPlan] = []
    long_wait_assigned = False
    # Spawned from the seed, not drawn from ``rng``: the vehicles drawn below must not change with it.
    mover_rng = np.random.default_rng(rng.bit_generator.seed_seq.spawn(1)[0]) if settings.turn_move_share < 1.0 else None  # type: ignore[attr-defined]
    for arm_index, entry in enumerate(location.arms):
        rate = (settings.minor_rate_per_s if entry.minor else settings.major_rate_per_s) * settings.scale
        options = _turn_probabilities(location, entry)
        for spawn_time in _poisson_times(rng, rate, -WARMUP_S, duration_s):
            exit_ = options[rng.choice(len(options), p=[p for _, p in options])][0]
            maneuver = location.true_maneuver(entry, exit_)
            is_truck = rng.random() < settings.truck_share
            if is_truck:
                length, width = rng.uniform(7.5, 12.0), rng.uniform(2.4, 2.6)
                cruise, lateral, accel = np.clip(rng.normal(9.5, 1.0), 7.0, 12.0), rng.uniform(1.3, 1.8), rng.uniform(0.8, 1.1)
            else:
                length, width = rng.uniform(3.9, 5.1), rng.uniform(1.7, 2.0)
                cruise, lateral, accel = np.clip(rng.normal(11.5, 1.5), 8.0, 14.5), rng.uniform(2.0, 3.0), rng.uniform(1.2, 2.0)
            if location.is_roundabout:
                # Everyone gives way to the ring: most slow down and go, some stop for a gap.
                stop, dwell = rng.random() < 0.3, rng.uniform(0.5, 3.0)
            elif entry.minor:
                stop, dwell = rng.random() < 0.75, rng.uniform(0.5, 6.0)
                if stop and not long_wait_assigned and 15.0 < spawn_time < duration_s - 60.0:
                    # One driver per recording waits half a minute: a long wait must not look parked.
                    dwell, long_wait_assigned = rng.uniform(28.0, 32.0), True
            elif maneuver == "left":
                stop, dwell = rng.random() < 0.35, rng.uniform(1.0, 5.0)
            else:
                stop, dwell = False, 0.0
            moves_over = mover_rng is None or bool(mover_rng.random() < settings.turn_move_share)
            # At a roundabout every route turns right onto the ring: there is no side to move over to.
            bias_scale = settings.turn_bias_scale if moves_over and not location.is_roundabout else 0.0
            if location.is_roundabout:
                priority = PRIORITY_MAJOR
            elif entry.minor:
                priority = PRIORITY_MINOR_RIGHT if maneuver == "right" else PRIORITY_MINOR
            else:
                priority = PRIORITY_MAJOR_LEFT if maneuver == "left" else PRIORITY_MAJOR
            plans.append(
                AgentPlan(
                    agent_class=AgentType.TRUCK_BUS.value if is_truck else AgentType.CAR.value,
                    path=vehicle_path(location, entry, exit_),
                    length_m=float(length),
                    width_m=float(width),
                    spawn_time_s=float(spawn_time),
                    cruise_mps=float(cruise),
                    lateral_accel_mps2=float(lateral),
                    accel_mps2=float(accel),
                    stop_at_line=bool(stop),
                    dwell_s=float(dwell),
                    entry_lane=arm_index,
                    exit_lane=location.arm_index(exit_.name),
                    wander_amplitude_m=float(rng.uniform(0.05, 0.3)),
                    wander_wavelength_m=float(rng.uniform(40.0, 120.0)),
                    wander_phase_rad=float(rng.uniform(0, 2 * math.pi)),
                    turn_bias_m=float({"left": -1.0, "right": 1.0}.get(maneuver, 0.0) * rng.uniform(0.25, 0.6)) * bias_scale,
                    entry_arm=entry.name,
                    exit_arm=exit_.name,
                    maneuver=maneuver,
                    priority=priority,
                )
            )
    return plans


def plan_bicycles(location: Location, rng: np.random.Generator, settings: TrafficSettings, duration_s: float) -> list[AgentPlan]:
    """Arrivals and routes of the bicycles of one recording."""
    plans = []
    routes = location.routes()
    for spawn_time in _poisson_times(rng, settings.bicycle_rate_per_s * settings.scale, -WARMUP_S, duration_s):
        entry, exit_ = routes[rng.integers(len(routes))]
        plans.append(
            AgentPlan(
                agent_class=AgentType.BICYCLE.value,
                path=vehicle_path(location, entry, exit_, lateral_m=1.1),
                length_m=0.0,
                width_m=0.0,
                spawn_time_s=float(spawn_time),
                cruise_mps=float(rng.uniform(3.5, 6.5)),
                lateral_accel_mps2=1.5,
                accel_mps2=0.8,
                wander_amplitude_m=float(rng.uniform(0.05, 0.25)),
                wander_wavelength_m=float(rng.uniform(20.0, 50.0)),
                wander_phase_rad=float(rng.uniform(0, 2 * math.pi)),
                entry_arm=entry.name,
                exit_arm=exit_.name,
                maneuver=location.true_maneuver(entry, exit_),
            )
        )
    return plans


def sidewalk_lateral_m(location: Location) -> float:
    """Sidewalk centre line, measured from the lane centre outwards."""
    return location.lane_width_m / 2 + 2.0


def plan_pedestrians(location: Location, rng: np.random.Generator, settings: TrafficSettings, duration_s: float) -> list[AgentPlan]:
    """Pedestrians walk a sidewalk towards the junction, cross the arm on the crosswalk, walk away."""
    plans = []
    side = sidewalk_lateral_m(location)
    crossing = location.crosswalk_m
    for spawn_time in _poisson_times(rng, settings.pedestrian_rate_per_s * settings.scale, -WARMUP_S, duration_s):
        arm = location.arms[rng.integers(len(location.arms))]
        inbound_first = rng.random() < 0.5
        start_distance = crossing + rng.uniform(8.0, 28.0)
        end_distance = crossing + rng.uniform(8.0, 28.0)
        first = location.lane_point(arm, start_distance, inbound_first, side)
        kerb_a = location.lane_point(arm, crossing, inbound_first, side)
        kerb_b = location.lane_point(arm, crossing, not inbound_first, side)
        last = location.lane_point(arm, end_distance, not inbound_first, side)
        jitter = unit(arm.angle_deg) * rng.uniform(-0.6, 0.6)
        path = polyline_path([first, kerb_a + jitter, kerb_b + jitter, last])
        kerb_arc = float(np.linalg.norm(kerb_a + jitter - first))
        path = Path(points_m=path.points_m, entry_end_m=kerb_arc, exit_start_m=float("inf"))
        plans.append(
            AgentPlan(
                agent_class=AgentType.PEDESTRIAN.value,
                path=path,
                length_m=0.0,
                width_m=0.0,
                spawn_time_s=float(spawn_time),
                cruise_mps=float(rng.uniform(1.0, 1.7)),
                lateral_accel_mps2=1.0,
                accel_mps2=0.8,
                stop_at_line=bool(rng.random() < 0.4),
                dwell_s=float(rng.uniform(1.0, 6.0)),
                wander_amplitude_m=float(rng.uniform(0.02, 0.15)),
                wander_wavelength_m=float(rng.uniform(6.0, 15.0)),
                wander_phase_rad=float(rng.uniform(0, 2 * math.pi)),
                entry_arm=arm.name,
                exit_arm=arm.name,
            )
        )
    return plans


@dataclass(frozen=True)
class ParkedCar:
    """A car that stands still for the whole recording (VFA must exclude it)."""

    position_m: np.ndarray
    heading_deg: float
    length_m: float
    width_m: float


def parking_spots(location: Location) -> list[tuple[Arm, float]]:
    """(arm, distance from centre) of the kerbside parking bays, on the outbound side."""
    arm = max(location.arms, key=location.arm_length_m)
    first = location.junction_radius_m + 14.0
    return [(arm, first + 6.5 * k) for k in range(4)]


def parking_lateral_m(location: Location) -> float:
    """How far from the road's centre line parked cars stand."""
    return location.lane_width_m / 2 + 1.3


def plan_parked(location: Location, rng: np.random.Generator) -> list[ParkedCar]:
    """The parked cars of one recording."""
    spots = parking_spots(location)
    chosen = rng.choice(len(spots), size=int(rng.integers(1, 3)), replace=False)
    cars = []
    for spot in sorted(chosen):
        arm, distance = spots[spot]
        cars.append(
            ParkedCar(
                position_m=location.lane_point(arm, distance, False, parking_lateral_m(location)),
                heading_deg=location.outbound_heading_deg(arm),
                length_m=float(rng.uniform(4.0, 4.8)),
                width_m=float(rng.uniform(1.75, 1.95)),
            )
        )
    return cars
