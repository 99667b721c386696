"""Roadmaps: the road regions and heading ranges of one location (``intent-roadmap/1``).

Coordinates are dataset metres (the frame of xCenter/yCenter). A road is a polygon plus an
inclusive heading range; a range with lo > hi wraps through 0. The maneuver of an (entry, exit)
road pair comes from the circular difference of the ranges' mid headings unless an explicit
transition overrides it.
"""

from __future__ import annotations

import copy
import json
import math
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
import pandas as pd
import shapely

from intent_core.constants import (
    MANEUVER_LEFT,
    MANEUVER_RIGHT,
    MANEUVER_STRAIGHT,
    MANEUVER_U_TURN,
    MANEUVER_UNKNOWN,
    MANEUVERS,
    ROAD_OVERLAP_SEPARATOR,
    ROAD_UNKNOWN,
    STRAIGHT_MAX_ABS_TURN_DEG,
    U_TURN_MIN_ABS_TURN_DEG,
)
from intent_core.errors import RoadmapError
from intent_core.fileio import atomic_write_text
from intent_core.workspace import Workspace

ROADMAP_FORMAT: Final[str] = "intent-roadmap/1"
FULL_CIRCLE_DEG: Final[float] = 360.0
BACKUP_SUFFIX: Final[str] = ".bak"

# Limits: far above any real junction (the lasso draws at most 40 vertices, inD's largest location
# has about 20 roads), low enough that validating and labelling stay well under a second.
MAX_ROADMAP_BYTES: Final[int] = 5 * 1024 * 1024
MAX_ROADS: Final[int] = 500
MAX_POLYGON_VERTICES: Final[int] = 2000
MAX_JSON_DEPTH: Final[int] = 32


def roadmap_filename(location_id: int) -> str:
    """Name of a location's roadmap file, in a data folder or in the workspace's roadmaps folder."""
    return f"location_{location_id}.roadmap.json"


LEGACY_DATASETS: Final[frozenset[str]] = frozenset({"", "ind"})
"""Datasets whose workspace roadmaps earlier versions saved directly in ``roadmaps/`` (inD's):
they are still found there, and moved into ``roadmaps/ind/`` when next saved."""
DEFAULT_ROADMAP_DATASET: Final[str] = "ind"


def workspace_roadmap_path(location_id: int, workspace: Workspace, dataset: str | None = None) -> Path:
    """Where the Roads page saves a location's roadmap: ``roadmaps/<dataset>/`` (inD's under
    ``roadmaps/ind/``), because location ids repeat across datasets (INTERACTION's 1 is not Bendplatz)."""
    return workspace.roadmaps_dir / (dataset or DEFAULT_ROADMAP_DATASET) / roadmap_filename(location_id)


def legacy_roadmap_path(location_id: int, workspace: Workspace, dataset: str | None = None) -> Path | None:
    """Where an earlier version saved the roadmap (``roadmaps/`` itself, inD only), or None."""
    return workspace.roadmaps_dir / roadmap_filename(location_id) if (dataset or "") in LEGACY_DATASETS else None


def find_roadmap_path(location_id: int, data_dir: Path | str, workspace: Workspace, dataset: str | None = None) -> Path | None:
    """The roadmap to use for a location: an edited one in the workspace (of the dataset, where it
    is now or where an earlier version saved it) wins over the data folder's."""
    for candidate in (
        workspace_roadmap_path(location_id, workspace, dataset),
        legacy_roadmap_path(location_id, workspace, dataset),
        Path(data_dir) / roadmap_filename(location_id),
    ):
        if candidate is not None and candidate.is_file():
            return candidate
    return None


def save_workspace_roadmap(roadmap: Roadmap, workspace: Workspace, dataset: str | None = None) -> tuple[Path, Path | None]:
    """Save an edited roadmap to :func:`workspace_roadmap_path` (atomically), the file it replaces
    kept as ``<name>.bak``; a roadmap still where an earlier version saved it is that backup, and
    leaves its old place. Returns the path and the backup (None when nothing was replaced)."""
    target = workspace_roadmap_path(roadmap.location_id, workspace, dataset)
    legacy = legacy_roadmap_path(roadmap.location_id, workspace, dataset)
    if not target.exists() and legacy is not None and legacy.is_file():
        target.parent.mkdir(parents=True, exist_ok=True)
        backup = target.with_suffix(target.suffix + BACKUP_SUFFIX)
        shutil.copy2(legacy, backup)
        roadmap.save(target)
        legacy.unlink()
        return target, backup
    return target, roadmap.save_with_backup(target)


def wrap_deg_signed(angle_deg: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to (-180, 180]."""
    wrapped = -((-np.asarray(angle_deg, dtype=float) + 180.0) % FULL_CIRCLE_DEG) + 180.0
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


def maneuver_from_turn(turn_deg: float) -> str:
    """The maneuver of a heading change already wrapped to (-180, 180]; left is positive."""
    if abs(turn_deg) <= STRAIGHT_MAX_ABS_TURN_DEG:
        return MANEUVER_STRAIGHT
    if STRAIGHT_MAX_ABS_TURN_DEG < turn_deg < U_TURN_MIN_ABS_TURN_DEG:
        return MANEUVER_LEFT
    if -U_TURN_MIN_ABS_TURN_DEG < turn_deg < -STRAIGHT_MAX_ABS_TURN_DEG:
        return MANEUVER_RIGHT
    return MANEUVER_U_TURN


@dataclass(frozen=True)
class HeadingRange:
    """Inclusive circular range of headings in degrees; ``lo_deg > hi_deg`` wraps through 0."""

    lo_deg: float
    hi_deg: float

    @property
    def width_deg(self) -> float:
        if self.hi_deg - self.lo_deg >= FULL_CIRCLE_DEG:
            return FULL_CIRCLE_DEG
        return (self.hi_deg - self.lo_deg) % FULL_CIRCLE_DEG

    @property
    def mid_deg(self) -> float:
        return (self.lo_deg + self.width_deg / 2.0) % FULL_CIRCLE_DEG

    def contains(self, heading_deg: np.ndarray) -> np.ndarray:
        """Whether each heading (any real number of degrees, shape (N,)) lies in the range."""
        heading = np.mod(np.asarray(heading_deg, dtype=float), FULL_CIRCLE_DEG)
        if self.width_deg >= FULL_CIRCLE_DEG:
            return np.ones(heading.shape, dtype=bool)
        lo, hi = self.lo_deg % FULL_CIRCLE_DEG, self.hi_deg % FULL_CIRCLE_DEG
        if lo <= hi:
            return np.asarray((heading >= lo) & (heading <= hi))
        return np.asarray((heading >= lo) | (heading <= hi))

    def to_list(self) -> list[float]:
        return [self.lo_deg, self.hi_deg]


@dataclass(frozen=True)
class Road:
    """One road region. ``polygon`` is a tuple of (x_m, y_m) vertices, not closed."""

    id: str
    polygon: tuple[tuple[float, float], ...]
    heading: HeadingRange
    extra: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def shape(self) -> shapely.Polygon:
        return shapely.Polygon(self.polygon)


@dataclass(frozen=True)
class Transition:
    """An explicit maneuver for an (entry, exit) road pair, overriding the geometry."""

    from_road: str
    to_road: str
    maneuver: str
    extra: dict[str, Any] = field(default_factory=dict, compare=False)


@dataclass
class Roadmap:
    """All road regions of one location, in roadmap order (the order of overlap labels)."""

    location_id: int
    roads: list[Road]
    transitions: list[Transition] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _validate(self)

    @property
    def road_ids(self) -> list[str]:
        return [road.id for road in self.roads]

    def road(self, road_id: str) -> Road:
        for road in self.roads:
            if road.id == road_id:
                return road
        raise KeyError(road_id)

    def geometric_maneuver(self, entry_road: str, exit_road: str) -> str:
        """The maneuver the heading ranges give, ignoring overrides; ``unknown`` if entry == exit."""
        if entry_road == exit_road:
            return MANEUVER_UNKNOWN
        turn = wrap_deg_signed(self.road(exit_road).heading.mid_deg - self.road(entry_road).heading.mid_deg)
        return maneuver_from_turn(float(turn))

    def maneuver(self, entry_road: str, exit_road: str) -> str:
        """The maneuver of an (entry, exit) pair: the override if there is one, else the geometry."""
        for transition in self.transitions:
            if transition.from_road == entry_road and transition.to_road == exit_road:
                return transition.maneuver
        return self.geometric_maneuver(entry_road, exit_road)

    def maneuver_table(self) -> pd.DataFrame:
        """Maneuver of every ordered road pair: index entry road, columns exit road."""
        ids = self.road_ids
        return pd.DataFrame(
            [[self.maneuver(entry, exit_) for exit_ in ids] for entry in ids],
            index=pd.Index(ids, name="entry"),
            columns=pd.Index(ids, name="exit"),
        )

    # Edits (the Roads page's): each returns a new, validated roadmap and leaves this one as it is.

    @classmethod
    def empty(cls, location_id: int) -> Roadmap:
        """A roadmap of ``location_id`` without roads."""
        return cls(location_id=location_id, roads=[])

    def _edited(self, change: Callable[[dict[str, Any]], None]) -> Roadmap:
        data = copy.deepcopy(self.to_dict())
        change(data)
        return Roadmap.from_dict(data, source="the edited roadmap")  # raises RoadmapError

    def _road_dict(self, data: dict[str, Any], road_id: str) -> dict[str, Any]:
        """Road ``road_id`` of ``data`` (the edit's own copy), or RoadmapError naming the roads there are."""
        roads: list[dict[str, Any]] = data["roads"]
        for road in roads:
            if road["id"] == road_id:
                return road
        raise RoadmapError(
            f"No road {road_id!r} in the roadmap of location {self.location_id} (it has {', '.join(self.road_ids) or 'none'})."
        )

    def with_road(self, road_id: str, polygon: Sequence[Sequence[float]], heading: HeadingRange) -> Roadmap:
        """This roadmap with a new road after the others; RoadmapError for a bad or taken name."""
        return self._edited(
            lambda data: data["roads"].append({"id": road_id.strip(), "polygon": [list(p) for p in polygon], "heading": heading.to_list()})
        )

    def with_road_changed(self, road_id: str, *, new_id: str | None = None, heading: Sequence[float] | None = None) -> Roadmap:
        """Road ``road_id`` renamed (the transitions follow the new name) and/or given a new heading range."""

        def change(data: dict[str, Any]) -> None:
            road = self._road_dict(data, road_id)
            if heading is not None:
                road["heading"] = [float(value) for value in heading]
            if new_id is not None and new_id.strip() != road_id:
                road["id"] = new_id.strip()
                for transition in data["transitions"]:
                    for end in ("from", "to"):
                        if transition[end] == road_id:
                            transition[end] = road["id"]

        return self._edited(change)

    def with_road_copied(self, road_id: str) -> Roadmap:
        """A copy of road ``road_id`` added under the first free name ``<id>_2``, ``<id>_3``, ..."""

        def change(data: dict[str, Any]) -> None:
            road = copy.deepcopy(self._road_dict(data, road_id))
            number = 2
            while f"{road_id}_{number}" in self.road_ids:
                number += 1
            road["id"] = f"{road_id}_{number}"
            data["roads"].append(road)

        return self._edited(change)

    def without_road(self, road_id: str) -> Roadmap:
        """This roadmap without road ``road_id`` and the transitions that name it."""

        def change(data: dict[str, Any]) -> None:
            self._road_dict(data, road_id)
            data["roads"] = [r for r in data["roads"] if r["id"] != road_id]
            data["transitions"] = [t for t in data["transitions"] if road_id not in (t["from"], t["to"])]

        return self._edited(change)

    def with_transition(self, entry_road: str, exit_road: str, maneuver: str | None) -> Roadmap:
        """The (entry, exit) pair's maneuver overridden, or with ``None`` given back to the geometry."""

        def change(data: dict[str, Any]) -> None:
            data["transitions"] = [t for t in data["transitions"] if (t["from"], t["to"]) != (entry_road, exit_road)]
            if maneuver is not None:
                data["transitions"].append({"from": entry_road, "to": exit_road, "maneuver": maneuver})

        return self._edited(change)

    # Serialisation -------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {"format": ROADMAP_FORMAT, "locationId": self.location_id}
        data.update({k: v for k, v in self.extra.items() if k not in ("format", "locationId", "roads", "transitions")})
        data["roads"] = [
            {
                "id": road.id,
                "polygon": [[x, y] for x, y in road.polygon],
                "heading": road.heading.to_list(),
                **{k: v for k, v in road.extra.items() if k not in ("id", "polygon", "heading")},
            }
            for road in self.roads
        ]
        data["transitions"] = [
            {
                "from": t.from_road,
                "to": t.to_road,
                "maneuver": t.maneuver,
                **{k: v for k, v in t.extra.items() if k not in ("from", "to", "maneuver")},
            }
            for t in self.transitions
        ]
        return data

    @classmethod
    def from_dict(cls, data: Any, source: str = "roadmap") -> Roadmap:
        """Build a roadmap from parsed JSON, raising RoadmapError with the offending road named."""
        if not isinstance(data, dict):
            raise RoadmapError(f"{source}: expected a JSON object at the top level, found {type(data).__name__}.")
        if data.get("format") != ROADMAP_FORMAT:
            raise RoadmapError(f"{source}: unknown format {data.get('format')!r} (expected {ROADMAP_FORMAT!r}).")
        location_id = data.get("locationId")
        if isinstance(location_id, bool) or not isinstance(location_id, int):
            raise RoadmapError(f"{source}: locationId must be an integer, found {location_id!r}.")
        raw_roads = data.get("roads")
        if not isinstance(raw_roads, list):
            raise RoadmapError(f"{source}: 'roads' must be a list, found {type(raw_roads).__name__}.")
        if len(raw_roads) > MAX_ROADS:
            raise RoadmapError(f"{source}: {len(raw_roads)} roads (a roadmap may have at most {MAX_ROADS}).")
        roads = [_road_from_dict(raw, index, source) for index, raw in enumerate(raw_roads)]
        raw_transitions = data.get("transitions", [])
        if not isinstance(raw_transitions, list):
            raise RoadmapError(f"{source}: 'transitions' must be a list, found {type(raw_transitions).__name__}.")
        transitions = [_transition_from_dict(raw, index, source) for index, raw in enumerate(raw_transitions)]
        extra = {k: v for k, v in data.items() if k not in ("format", "locationId", "roads", "transitions")}
        try:
            return cls(location_id=location_id, roads=roads, transitions=transitions, extra=extra)
        except RoadmapError as error:
            raise RoadmapError(f"{source}: {error}") from None

    @classmethod
    def load(cls, path: Path | str) -> Roadmap:
        path = Path(path)
        if not path.is_file():
            raise RoadmapError(f"Roadmap file {path} does not exist (expected an {ROADMAP_FORMAT} JSON file).")
        size = path.stat().st_size
        if size > MAX_ROADMAP_BYTES:
            raise RoadmapError(f"{path.name}: the file has {size:,} bytes (a roadmap may have at most {MAX_ROADMAP_BYTES:,}).")
        return cls.loads(path.read_bytes(), source=path.name)

    @classmethod
    def loads(cls, text: str | bytes, source: str = "roadmap") -> Roadmap:
        """Parse roadmap JSON text (an upload, a file's bytes), within the size and depth limits."""
        if len(text) > MAX_ROADMAP_BYTES:
            raise RoadmapError(f"{source}: the file has {len(text):,} bytes (a roadmap may have at most {MAX_ROADMAP_BYTES:,}).")
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise RoadmapError(f"{source}: not valid JSON (line {error.lineno}, column {error.colno}: {error.msg}).") from None
        except UnicodeDecodeError:
            raise RoadmapError(f"{source}: not a UTF-8 text file (expected an {ROADMAP_FORMAT} JSON file).") from None
        except RecursionError:
            raise RoadmapError(f"{source}: JSON nested too deeply (a roadmap nests at most {MAX_JSON_DEPTH} levels).") from None
        if _json_depth(data) > MAX_JSON_DEPTH:
            raise RoadmapError(f"{source}: JSON nested too deeply (a roadmap nests at most {MAX_JSON_DEPTH} levels).")
        return cls.from_dict(data, source=source)

    def dumps(self) -> str:
        return json.dumps(self.to_dict(), indent=2) + "\n"

    def save(self, path: Path | str) -> None:
        """Write atomically: a crash mid-write leaves the previous file intact."""
        atomic_write_text(path, self.dumps())

    def save_with_backup(self, path: Path | str) -> Path | None:
        """Save atomically, first copying the file it replaces to ``<name>.bak``; returns the backup."""
        path = Path(path)
        backup = None
        if path.exists():
            backup = path.with_suffix(path.suffix + BACKUP_SUFFIX)
            shutil.copy2(path, backup)
        self.save(path)
        return backup


def _json_depth(data: Any) -> int:
    """Nesting depth of parsed JSON, without recursion (a hostile file must not exhaust the stack)."""
    deepest, stack = 0, [(data, 1)]
    while stack:
        value, depth = stack.pop()
        if isinstance(value, (dict, list)):
            deepest = max(deepest, depth)
            if deepest > MAX_JSON_DEPTH:
                return deepest
            stack.extend((child, depth + 1) for child in (value.values() if isinstance(value, dict) else value))
    return deepest


def _finite_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _road_from_dict(raw: Any, index: int, source: str) -> Road:
    if not isinstance(raw, dict):
        raise RoadmapError(f"{source}: road #{index + 1} must be an object, found {type(raw).__name__}.")
    road_id = raw.get("id")
    if not isinstance(road_id, str) or not road_id.strip():
        raise RoadmapError(f"{source}: road #{index + 1} needs a non-empty string 'id', found {road_id!r}.")
    label = f"{source}: road {road_id!r}"
    polygon = raw.get("polygon")
    if not isinstance(polygon, list) or not all(isinstance(p, (list, tuple)) and len(p) == 2 for p in polygon):
        raise RoadmapError(f"{label}: 'polygon' must be a list of [x, y] pairs.")
    if len(polygon) > MAX_POLYGON_VERTICES:
        raise RoadmapError(f"{label}: polygon has {len(polygon)} points (at most {MAX_POLYGON_VERTICES}).")
    if not all(_finite_number(x) and _finite_number(y) for x, y in polygon):
        raise RoadmapError(f"{label}: polygon has a non-finite or non-numeric coordinate (expected metres as numbers).")
    heading = raw.get("heading")
    if not isinstance(heading, (list, tuple)) or len(heading) != 2 or not all(_finite_number(h) for h in heading):
        raise RoadmapError(f"{label}: 'heading' must be [lo, hi] in degrees, found {heading!r}.")
    extra = {k: v for k, v in raw.items() if k not in ("id", "polygon", "heading")}
    return Road(
        id=road_id,
        polygon=tuple((float(x), float(y)) for x, y in polygon),
        heading=HeadingRange(float(heading[0]), float(heading[1])),
        extra=extra,
    )


def _transition_from_dict(raw: Any, index: int, source: str) -> Transition:
    if not isinstance(raw, dict):
        raise RoadmapError(f"{source}: transition #{index + 1} must be an object, found {type(raw).__name__}.")
    for key in ("from", "to", "maneuver"):
        if not isinstance(raw.get(key), str):
            raise RoadmapError(f"{source}: transition #{index + 1} needs a string {key!r}, found {raw.get(key)!r}.")
    extra = {k: v for k, v in raw.items() if k not in ("from", "to", "maneuver")}
    return Transition(from_road=raw["from"], to_road=raw["to"], maneuver=raw["maneuver"], extra=extra)


def _validate(roadmap: Roadmap) -> None:
    if len(roadmap.roads) > MAX_ROADS:
        raise RoadmapError(f"{len(roadmap.roads)} roads (a roadmap may have at most {MAX_ROADS}).")
    seen: set[str] = set()
    for road in roadmap.roads:
        label = f"road {road.id!r}"
        if road.id in seen:
            raise RoadmapError(f"{label} appears twice (road ids must be unique).")
        if ROAD_OVERLAP_SEPARATOR in road.id or road.id == ROAD_UNKNOWN:
            raise RoadmapError(f"{label}: the id may not be {ROAD_UNKNOWN!r} or contain {ROAD_OVERLAP_SEPARATOR!r}.")
        seen.add(road.id)
        if len(road.polygon) < 3:
            raise RoadmapError(f"{label}: polygon has {len(road.polygon)} points (expected at least 3).")
        if not all(math.isfinite(x) and math.isfinite(y) for x, y in road.polygon):
            raise RoadmapError(f"{label}: polygon has a non-finite coordinate.")
        if len(road.polygon) > MAX_POLYGON_VERTICES:
            raise RoadmapError(f"{label}: polygon has {len(road.polygon)} points (at most {MAX_POLYGON_VERTICES}).")
        shape = road.shape
        # shapely's area and validity checks are O(N log N); a pairwise test of the vertices was N².
        if shapely.MultiPoint(road.polygon).convex_hull.area == 0:
            raise RoadmapError(f"{label}: polygon has zero area (its points lie on one line).")
        if not shape.is_valid:
            raise RoadmapError(f"{label}: polygon crosses itself ({shapely.is_valid_reason(shape)}).")
        lo, hi = road.heading.lo_deg, road.heading.hi_deg
        for value in (lo, hi):
            if not (math.isfinite(value) and 0.0 <= value <= FULL_CIRCLE_DEG):
                raise RoadmapError(f"{label}: heading {value} is outside [0, 360] degrees.")
    for transition in roadmap.transitions:
        for end in (transition.from_road, transition.to_road):
            if end not in seen:
                raise RoadmapError(
                    f"transition {transition.from_road!r} -> {transition.to_road!r} names unknown road {end!r} "
                    f"(known: {', '.join(sorted(seen))})."
                )
        if transition.maneuver not in MANEUVERS:
            raise RoadmapError(
                f"transition {transition.from_road!r} -> {transition.to_road!r}: unknown maneuver {transition.maneuver!r} "
                f"(expected one of {', '.join(MANEUVERS)})."
            )
