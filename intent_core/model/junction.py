"""Junction-relative inputs: where a vehicle is on its way through the junction, from the roadmap.

Absolute positions name a lane only at the junction a model was trained on. These columns say the
same things in terms every junction has, computed from the track and the location's roadmap:

- the junction's centre seen from the vehicle (forward and to its left, m);
- its entry road: how far it has turned from the road's direction (rad), how far it still is from
  the road's inner end (m, along the road) and how far left of the road's axis it drives (m);
- how far left of where the recording's traffic on that entry road drives (m): the offset from
  the axis minus its median over the vehicles VFA keeps (no pedestrian, bicycle or parked car),
  moving, 30 to 80 m before the junction on that road (before they move over for their turn;
  from 10 m on where the view ends sooner). It is the recording's, whatever part of its tracks is
  computed. The axis is where someone drew the polygon: 0.1 m off moves it by 0.1 m, and one
  polygon for both directions (as the paper's boxes were) by half a road; the traffic's own line
  stays where the lanes are;
- the number of arms;
- per maneuver (straight, left, right): whether an exit road lies that way from the entry road,
  and how far the vehicle still has to turn to drive along it (rad).

Measured and dropped (leave-one-location-out, README): where each exit road's inner end lies seen
from the vehicle. It describes one junction's size and shape, and both the network and the trees
on these inputs did better at new junctions without it. For the same reason the ``entry`` feature
set (the transfer preset's) leaves out the centre, the arm count and the exits' turns: with four
training junctions they name the junction, and a network learnt per-junction rules from them (the
exits' presence says what the turns' values said, in terms every junction shares).

Every value is a distance or an angle between the vehicle and the roadmap, so moving or rotating
a junction together with its tracks leaves them unchanged. Only differences of headings are used,
and the centre, the roads' axes and ends move with the roadmap.

The roadmap's geometry: each road's axis runs through its polygon's vertex mean along its heading
range's mid heading. The centre is the point closest (least squares) to every axis; an axis far
from the others (a second junction's road) is dropped and the centre refitted once. A road whose
direction points at the centre is an entry road, any other an exit road.

Entry road of a row: the entry road the track last occupied alone (RLA's unique road), so it is
kept through the junction and after; before a track first occupies one, the entry road nearest to
it whose heading range holds its heading (any entry road when none does).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Final

import numpy as np
import pandas as pd
import shapely

from intent_core.constants import EXCLUDED_NONE, MANEUVER_LEFT, MANEUVER_RIGHT, MANEUVER_STRAIGHT
from intent_core.data.recording import track_runs
from intent_core.labelling.rla import NO_UNIQUE_ROAD, label_roads
from intent_core.labelling.vfa import exclusion_reasons
from intent_core.roadmap import maneuver_from_turn, wrap_deg_signed

if TYPE_CHECKING:
    from intent_core.data.recording import Recording
    from intent_core.roadmap import Roadmap

SECTORS: Final[tuple[tuple[str, str, float], ...]] = (
    (MANEUVER_STRAIGHT, "Straight", 0.0),
    (MANEUVER_LEFT, "Left", 90.0),
    (MANEUVER_RIGHT, "Right", -90.0),
)
"""(maneuver, column infix, the turn in degrees an ideal exit that way needs)."""
CENTRE_COLUMNS: Final[tuple[str, ...]] = ("jCentreFwd", "jCentreLat")
ENTRY_COLUMNS: Final[tuple[str, ...]] = ("jEntryTurn", "jEntryAlong", "jEntryAcross")
ARMS_COLUMNS: Final[tuple[str, ...]] = ("jArms",)
EXIT_COLUMNS: Final[tuple[str, ...]] = tuple(f"jExit{infix}{part}" for _, infix, _ in SECTORS for part in ("", "Turn"))
EXIT_PRESENCE_COLUMNS: Final[tuple[str, ...]] = tuple(f"jExit{infix}" for _, infix, _ in SECTORS)
"""Per maneuver, 1 where an exit road lies that way from the entry road, else 0."""
TRAFFIC_COLUMNS: Final[tuple[str, ...]] = ("jEntryAcrossTraffic",)
"""How far left of the traffic's median line on its entry road a vehicle drives (m)."""
CENTRED_COLUMNS: Final[tuple[str, ...]] = ("jEntryToCentre", "jEntryAcrossLine")
"""The same two things measured from the junction's centre instead of the entry road's inner end:
how far the vehicle still is from the centre along its entry road (m), and how far left of its
traffic's line it drives (m), the line taken TRAFFIC_FROM_M to TRAFFIC_TO_M before the centre.
Where a polygon ends (over the centre, as the generator draws them, or at the junction's edge, as
a lanelet2 map's and most annotators' do) then changes neither."""
JUNCTION_COLUMNS: Final[tuple[str, ...]] = CENTRE_COLUMNS + ENTRY_COLUMNS + ARMS_COLUMNS + EXIT_COLUMNS
"""The junction-relative columns of the ``junction`` feature set (its models' inputs)."""
ALL_JUNCTION_COLUMNS: Final[tuple[str, ...]] = JUNCTION_COLUMNS + TRAFFIC_COLUMNS + CENTRED_COLUMNS
"""Every junction-relative column, in the order :func:`junction_columns` returns them."""
TRAFFIC_FROM_M: Final[float] = 30.0
TRAFFIC_TO_M: Final[float] = 80.0
"""The traffic's line on an entry road is taken from this far to this far before its inner end
(along the road, on it or on its line beyond it): upstream of where vehicles move over for their
turn (measured: the line over the last 50 m moved with each road's share of turns, by up to
0.27 m; from 30 to 80 m, by 0.05 m in most roads)."""
TRAFFIC_NEAR_FROM_M: Final[float] = 10.0
"""Where a recording's view ends less than TRAFFIC_FROM_M before an entry road's inner end (a
smaller view, or an arm that leaves it soon), that road's line is taken from this far on instead:
the turning traffic has begun to move over there (over the 51 entry roads of the five generated
junctions, the line from 10 to 28 m lies 0.15 m rms (0.32 m at most) from the one from 30 m on).
A hand-drawn polygon's axis, the fallback before, lies 0.3 m or more off the lane, and one polygon
for both directions half a road."""
TRAFFIC_MAX_TURN_RAD: Final[float] = 0.5
"""Rows heading more than this away from their entry road's direction do not count."""
TRAFFIC_MIN_SPEED_MPS: Final[float] = 2.0
"""Rows slower than this (waiting, parked) do not count towards the traffic's line."""
TRAFFIC_MIN_ROWS: Final[int] = 25
"""An entry road with fewer counted rows than this (from TRAFFIC_FROM_M on, else from
TRAFFIC_NEAR_FROM_M on) keeps its axis as the line (offset 0)."""
AXIS_OUTLIER_M: Final[float] = 15.0
"""An axis farther than this (and than twice the median) from the fitted centre is another junction's."""


@dataclass(frozen=True)
class JunctionGeometry:
    """A roadmap's junction. Per road (R,): ``origin_m`` (R, 2) its axis point, ``direction``
    (R, 2) unit vectors of its mid heading, ``mid_heading_deg``, ``inbound`` (an entry road),
    ``inner_m`` (R, 2) the point of its axis at its inner end (nearest the centre)."""

    centre_m: np.ndarray
    origin_m: np.ndarray
    direction: np.ndarray
    mid_heading_deg: np.ndarray
    inbound: np.ndarray
    inner_m: np.ndarray

    @property
    def arm_count(self) -> int:
        """The number of entry roads (one per arm of a junction drawn road by road)."""
        return int(self.inbound.sum())

    @classmethod
    def of(cls, roadmap: Roadmap) -> JunctionGeometry:
        """The junction of ``roadmap`` (see the module docstring)."""
        mids = np.array([road.heading.mid_deg for road in roadmap.roads], dtype=float)
        radians = np.radians(mids)
        direction = np.stack([np.cos(radians), np.sin(radians)], axis=1)
        origin = np.array([np.mean(np.asarray(road.polygon, dtype=float), axis=0) for road in roadmap.roads])
        centre = _closest_point(origin, direction, np.ones(len(origin), dtype=bool))
        normal = np.stack([-direction[:, 1], direction[:, 0]], axis=1)
        distance = np.abs(np.einsum("ij,ij->i", centre[None, :] - origin, normal))
        kept = distance <= max(AXIS_OUTLIER_M, 2.0 * float(np.median(distance)))
        if not kept.all() and kept.sum() >= 2:
            centre = _closest_point(origin, direction, kept)
        inbound = np.einsum("ij,ij->i", centre[None, :] - origin, direction) > 0
        # The inner end: the vertex projection along the axis nearest the centre.
        inner = np.empty_like(origin)
        for index, road in enumerate(roadmap.roads):
            along = (np.asarray(road.polygon, dtype=float) - origin[index]) @ direction[index]
            inner[index] = origin[index] + direction[index] * (along.max() if inbound[index] else along.min())
        return cls(centre_m=centre, origin_m=origin, direction=direction, mid_heading_deg=mids, inbound=inbound, inner_m=inner)


def _closest_point(origin: np.ndarray, direction: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """The point (2,) nearest (least squares) to the lines through ``origin`` along ``direction``
    (R, 2) where ``kept``; the mean origin when the lines are (nearly) parallel."""
    normal = np.stack([-direction[kept, 1], direction[kept, 0]], axis=1)
    matrix = normal.T @ normal
    if len(normal) < 2 or np.linalg.cond(matrix) > 1e6:
        return np.asarray(origin[kept].mean(axis=0))
    target = (normal * np.einsum("ij,ij->i", normal, origin[kept])[:, None]).sum(axis=0)
    return np.linalg.solve(matrix, target)


def _in_vehicle_frame(dx: np.ndarray, dy: np.ndarray, cos_h: np.ndarray, sin_h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return dx * cos_h + dy * sin_h, -dx * sin_h + dy * cos_h


def _last_row_so_far(mask: np.ndarray, track_ids: np.ndarray) -> np.ndarray:
    """Per row (N,), the last row up to it of the same track where ``mask`` holds, else -1
    (rows sorted by track, then frame)."""
    count = len(mask)
    starts, _ = track_runs(track_ids)
    run_start = np.repeat(starts, np.diff(np.append(starts, count)))
    filled = np.maximum.accumulate(np.where(mask, np.arange(count), -1))
    return np.where(filled >= run_start, filled, -1)


def entry_roads(tracks: pd.DataFrame, roadmap: Roadmap, geometry: JunctionGeometry) -> np.ndarray:
    """Index (N,) of each row's entry road (see the module docstring), -1 without entry roads.

    ``tracks`` is sorted by trackId then frame.
    """
    count = len(tracks)
    inbound_index = np.flatnonzero(geometry.inbound)
    if count == 0 or len(inbound_index) == 0:
        return np.full(count, -1, dtype=np.int64)
    unique = label_roads(tracks, roadmap).unique_road.astype(np.int64)
    on_entry = (unique != NO_UNIQUE_ROAD) & geometry.inbound[np.maximum(unique, 0)]
    filled = _last_row_so_far(on_entry, tracks["trackId"].to_numpy())  # the last entry road occupied alone
    seen = filled >= 0
    entry = np.where(seen, unique[np.maximum(filled, 0)], -1)
    missing = np.flatnonzero(~seen)
    if len(missing):
        x, y = tracks["xCenter"].to_numpy()[missing], tracks["yCenter"].to_numpy()[missing]
        heading = tracks["heading"].to_numpy()[missing]
        shapes = np.array([roadmap.roads[i].shape for i in inbound_index], dtype=object)
        points = shapely.points(x, y)
        distance = shapely.distance(points[:, None], shapes[None, :])
        fits = np.stack([roadmap.roads[i].heading.contains(heading) for i in inbound_index], axis=1)
        score = distance + np.where(fits, 0.0, 1e6)
        entry[missing] = inbound_index[np.argmin(score, axis=1)]
    return entry


def _traffic_lines(
    across: np.ndarray, along: np.ndarray, turn: np.ndarray, entry: np.ndarray, counted: np.ndarray, road_count: int
) -> np.ndarray:
    """Per road (R,), the median offset from its axis (``across``, N) of the ``counted`` rows whose
    entry road it is, from TRAFFIC_FROM_M to TRAFFIC_TO_M before the point ``along`` measures to
    (the road's inner end for ``traffic``, the junction's centre for ``centred``) and
    heading its way (``turn``); from TRAFFIC_NEAR_FROM_M on for a road with fewer than
    TRAFFIC_MIN_ROWS of them; 0 for a road with too few either way."""
    usable = counted & (entry >= 0) & (along <= TRAFFIC_TO_M) & (np.abs(turn) <= TRAFFIC_MAX_TURN_RAD)
    lines = np.zeros(road_count)
    found = np.zeros(road_count, dtype=bool)
    for from_m in (TRAFFIC_FROM_M, TRAFFIC_NEAR_FROM_M):
        rows = usable & (along >= from_m) & ~found[np.maximum(entry, 0)]
        if not rows.any():
            continue
        grouped = pd.DataFrame({"road": entry[rows], "across": across[rows]}).groupby("road")["across"]
        medians, sizes = grouped.median(), grouped.size()
        kept = sizes.index[sizes >= TRAFFIC_MIN_ROWS].to_numpy()
        lines[kept] = medians[kept].to_numpy()
        found[kept] = True
    return lines


def traffic_rows(recording: Recording) -> np.ndarray:
    """Boolean (N,) over the recording's rows: the tracks VFA keeps (no pedestrian, bicycle or
    parked car), whose moving rows give each entry road's traffic line."""
    reasons = exclusion_reasons(recording.tracks, recording.tracks_meta)
    kept = reasons.index.to_numpy()[reasons.to_numpy() == EXCLUDED_NONE]
    return np.isin(recording.tracks["trackId"].to_numpy(), kept)


def junction_columns(
    tracks: pd.DataFrame, roadmap: Roadmap, traffic: np.ndarray | None = None, columns: Sequence[str] | None = None
) -> pd.DataFrame:
    """The junction-relative columns ``columns`` (default :data:`ALL_JUNCTION_COLUMNS`, in that
    order) of every row of ``tracks`` (sorted by trackId then frame), float32, index kept.
    ``jEntryAcrossTraffic`` is measured from each entry road's traffic line, the median offset of
    the moving rows ``traffic`` (N, bool) of these tracks (None: every row; bicycles along the kerb
    would pull the line aside). Only what the wanted columns need is computed: a model reads a
    few of them, and at 4M rows each is 32 MB while it is made."""
    asked = set(ALL_JUNCTION_COLUMNS if columns is None else columns)
    wanted = [name for name in ALL_JUNCTION_COLUMNS if name in asked]
    unknown = sorted(asked - set(ALL_JUNCTION_COLUMNS))
    if unknown:
        raise ValueError(f"Unknown junction column {', '.join(unknown)} (expected some of {', '.join(ALL_JUNCTION_COLUMNS)}).")
    if not roadmap.roads:
        empty = np.zeros((len(tracks), len(wanted)), dtype=np.float32)
        return pd.DataFrame(empty, columns=wanted, index=tracks.index)
    want = set(wanted)
    geometry = JunctionGeometry.of(roadmap)
    x, y = tracks["xCenter"].to_numpy(dtype=float), tracks["yCenter"].to_numpy(dtype=float)
    heading_deg = tracks["heading"].to_numpy(dtype=float)
    out: dict[str, np.ndarray] = {}
    if want & set(CENTRE_COLUMNS):
        radians = np.radians(heading_deg)
        out["jCentreFwd"], out["jCentreLat"] = _in_vehicle_frame(
            geometry.centre_m[0] - x, geometry.centre_m[1] - y, np.cos(radians), np.sin(radians)
        )
    entry = entry_roads(tracks, roadmap, geometry)
    known = entry >= 0
    road = np.maximum(entry, 0)
    direction = geometry.direction[road]
    lined = want & {"jEntryAcrossTraffic", "jEntryAcrossLine"}
    turn = np.where(known, np.radians(wrap_deg_signed(heading_deg - geometry.mid_heading_deg[road])), 0.0)
    out["jEntryTurn"] = turn
    if want & {"jEntryAlong", "jEntryAcrossTraffic"}:
        to_inner_x, to_inner_y = geometry.inner_m[road, 0] - x, geometry.inner_m[road, 1] - y
        out["jEntryAlong"] = np.where(known, to_inner_x * direction[:, 0] + to_inner_y * direction[:, 1], 0.0)
        del to_inner_x, to_inner_y
    if want & {"jEntryAcross"} or lined:
        from_origin_x, from_origin_y = x - geometry.origin_m[road, 0], y - geometry.origin_m[road, 1]
        out["jEntryAcross"] = np.where(known, -from_origin_x * direction[:, 1] + from_origin_y * direction[:, 0], 0.0)
        del from_origin_x, from_origin_y
    if lined:
        counted = np.ones(len(x), dtype=bool) if traffic is None else np.asarray(traffic, dtype=bool)
        if "xVelocity" in tracks.columns and "yVelocity" in tracks.columns:
            speed = np.hypot(tracks["xVelocity"].to_numpy(dtype=float), tracks["yVelocity"].to_numpy(dtype=float))
            counted = counted & (speed >= TRAFFIC_MIN_SPEED_MPS)
    if "jEntryAcrossTraffic" in want:
        lines_m = _traffic_lines(out["jEntryAcross"], out["jEntryAlong"], turn, entry, counted, len(geometry.inbound))
        out["jEntryAcrossTraffic"] = np.where(known, out["jEntryAcross"] - lines_m[road], 0.0)
    if want & {"jEntryToCentre", "jEntryAcrossLine"}:
        to_centre_x, to_centre_y = geometry.centre_m[0] - x, geometry.centre_m[1] - y
        out["jEntryToCentre"] = np.where(known, to_centre_x * direction[:, 0] + to_centre_y * direction[:, 1], 0.0)
        del to_centre_x, to_centre_y
    if "jEntryAcrossLine" in want:
        centred_lines_m = _traffic_lines(out["jEntryAcross"], out["jEntryToCentre"], turn, entry, counted, len(geometry.inbound))
        out["jEntryAcrossLine"] = np.where(known, out["jEntryAcross"] - centred_lines_m[road], 0.0)
    if "jArms" in want:
        out["jArms"] = np.full(len(x), float(geometry.arm_count))

    if want & set(EXIT_COLUMNS):
        # Per entry road, the exit road chosen for each maneuver (the one nearest its ideal turn).
        road_count = len(geometry.inbound)
        chosen = np.full((road_count, len(SECTORS)), -1, dtype=np.int64)
        for entry_index in np.flatnonzero(geometry.inbound):
            turns = np.asarray(wrap_deg_signed(geometry.mid_heading_deg - geometry.mid_heading_deg[entry_index]), dtype=float)
            for sector, (maneuver, _, ideal_deg) in enumerate(SECTORS):
                candidates = [i for i in np.flatnonzero(~geometry.inbound) if maneuver_from_turn(float(turns[i])) == maneuver]
                if candidates:
                    chosen[entry_index, sector] = min(candidates, key=lambda i: abs(float(turns[i]) - ideal_deg))
        for sector, (_, infix, _) in enumerate(SECTORS):
            exit_road = np.where(known, chosen[road, sector], -1)
            present = exit_road >= 0
            out[f"jExit{infix}"] = present.astype(float)
            if f"jExit{infix}Turn" in want:
                exit_turn = np.radians(wrap_deg_signed(geometry.mid_heading_deg[np.maximum(exit_road, 0)] - heading_deg))
                out[f"jExit{infix}Turn"] = np.where(present, exit_turn, 0.0)
    return pd.DataFrame({name: out[name].astype(np.float32) for name in wanted}, index=tracks.index)


def with_junction_columns(
    recording: Recording, roadmap: Roadmap, track_ids: np.ndarray | None = None, columns: Sequence[str] | None = None
) -> Recording:
    """The recording with the junction columns ``columns`` (default :data:`ALL_JUNCTION_COLUMNS`;
    a model's own, :func:`model_junction_columns`, where only it reads them) added to its tracks
    (every junction column already there is replaced), each entry road's traffic line measured on
    its traffic (:func:`traffic_rows`). With ``track_ids``, cut to those tracks, with the same
    values as the whole recording's: only the rows of these tracks and of the traffic are computed
    (a track's columns come from its own rows and the lines), so parked cars and pedestrians, most
    of a recording's rows, never are."""
    tracks = recording.tracks.drop(columns=[c for c in ALL_JUNCTION_COLUMNS if c in recording.tracks.columns])
    traffic = traffic_rows(recording)
    wanted = np.ones(len(tracks), dtype=bool) if track_ids is None else np.isin(tracks["trackId"].to_numpy(), np.asarray(track_ids))
    computed = traffic | wanted
    part = tracks if computed.all() else tracks[computed].reset_index(drop=True)
    added = junction_columns(part, roadmap, traffic[computed], columns)
    keep = wanted[computed]
    if not keep.all():
        part, added = part[keep].reset_index(drop=True), added[keep].reset_index(drop=True)
    return replace(recording, tracks=pd.concat([part, added], axis=1))


def model_junction_columns(input_columns: Sequence[str]) -> tuple[str, ...]:
    """The junction columns among a model's input columns, in ALL_JUNCTION_COLUMNS order."""
    inputs = set(input_columns)
    return tuple(name for name in ALL_JUNCTION_COLUMNS if name in inputs)


def past_exit(tracks: pd.DataFrame, roadmap: Roadmap) -> np.ndarray:
    """Boolean (N,): the row's track has already occupied an exit road alone (its maneuver has
    happened, so there is nothing left to predict). ``tracks`` is sorted by trackId then frame."""
    count = len(tracks)
    if count == 0 or not roadmap.roads:
        return np.zeros(count, dtype=bool)
    geometry = JunctionGeometry.of(roadmap)
    unique = label_roads(tracks, roadmap).unique_road.astype(np.int64)
    on_exit = (unique != NO_UNIQUE_ROAD) & ~geometry.inbound[np.maximum(unique, 0)]
    return _last_row_so_far(on_exit, tracks["trackId"].to_numpy()) >= 0
