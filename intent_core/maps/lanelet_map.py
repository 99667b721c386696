"""Lanelet2 maps (OSM XML): read with the ``lanelet2`` package into plain arrays in dataset metres.

Two placements, because the datasets store their maps differently:

- INTERACTION: the map's lat/lon project with a UTM projector at origin (0, 0), offset by the
  origin's own UTM position, exactly as the dataset's tools do; the result *is* the tracks' frame.
- levelX (inD, rounD, uniD): the map holds real lat/lon; they project to absolute UTM in the zone
  of the recording's location, and the recording's ``xUtmOrigin``/``yUtmOrigin`` is subtracted.

The XML is checked with the standard library first, so every bad map gets one sentence of ours
(not XML, no lanelets, a lanelet without its bounds) rather than lanelet2's list of errors.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Final

import numpy as np
import shapely

from intent_core.errors import IntentError

MAX_MAP_BYTES: Final[int] = 200 * 1024 * 1024
"""Largest map file read (real junction maps are well under 10 MB)."""
NON_VEHICLE_SUBTYPES: Final[frozenset[str]] = frozenset({"crosswalk", "walkway", "stairs", "bicycle_lane", "pedestrian", "parking"})
"""Lanelet subtypes no car drives on: they never become road regions."""


class MapError(IntentError, ValueError):
    """A lanelet2 map file is missing, is not a map, or cannot be placed."""


@dataclass(frozen=True)
class MapProjection:
    """How a map's lat/lon become dataset metres.

    ``offset_origin``: project with a UTM projector at (``lat_deg``, ``lon_deg``) and subtract the
    origin's own position (INTERACTION, origin (0, 0)). Otherwise project to absolute UTM in the
    zone of (``lat_deg``, ``lon_deg``) and subtract (``x_origin_m``, ``y_origin_m``) (levelX).
    """

    lat_deg: float = 0.0
    lon_deg: float = 0.0
    offset_origin: bool = True
    x_origin_m: float = 0.0
    y_origin_m: float = 0.0

    def projector(self) -> Any:
        """The lanelet2 projector of this placement."""
        from lanelet2.io import Origin
        from lanelet2.projection import UtmProjector

        return UtmProjector(Origin(self.lat_deg, self.lon_deg), self.offset_origin, False)

    @property
    def shift_m(self) -> np.ndarray:
        """What is subtracted from the projector's output, (2,)."""
        return np.array([self.x_origin_m, self.y_origin_m]) if not self.offset_origin else np.zeros(2)

    def describe(self) -> str:
        """One line for people: which projection, which origin."""
        if self.offset_origin:
            return f"UTM projector at origin ({self.lat_deg:g}, {self.lon_deg:g}), offset by the origin"
        return (
            f"UTM in the zone of ({self.lat_deg:g}, {self.lon_deg:g}), minus the UTM origin ({self.x_origin_m:.3f}, {self.y_origin_m:.3f})"
        )


@dataclass(frozen=True)
class MapLine:
    """One linestring (a lane bound, kerb, marking): ``points_m`` (N, 2) and its OSM tags."""

    id: int
    points_m: np.ndarray
    tags: dict[str, str] = field(default_factory=dict)

    @property
    def kind(self) -> str:
        """The OSM ``type`` tag (curbstone, line_thin, virtual, ...), empty when untagged."""
        return self.tags.get("type", "")


@dataclass(frozen=True)
class MapLanelet:
    """One lanelet: its bounds and centreline, (N, 2) arrays in travel order, and its OSM tags."""

    id: int
    left_m: np.ndarray
    right_m: np.ndarray
    centre_m: np.ndarray
    left_id: int
    right_id: int
    tags: dict[str, str] = field(default_factory=dict)

    @property
    def subtype(self) -> str:
        """The OSM ``subtype`` tag, ``road`` when untagged (lanelet2's default)."""
        return self.tags.get("subtype", "road")

    @property
    def for_vehicles(self) -> bool:
        """Whether cars drive on it (not a crosswalk, walkway, bicycle lane, ...)."""
        return self.subtype not in NON_VEHICLE_SUBTYPES and self.tags.get("participant:vehicle", "yes") != "no"

    @cached_property
    def polygon(self) -> shapely.Polygon:
        """The area between the bounds (valid: a bow-tie is repaired)."""
        ring = np.concatenate([self.left_m, self.right_m[::-1]])
        return shapely.make_valid(shapely.Polygon(ring)) if len(ring) >= 3 else shapely.Polygon()

    @cached_property
    def length_m(self) -> float:
        """Length of the centreline."""
        return float(np.linalg.norm(np.diff(self.centre_m, axis=0), axis=1).sum())


@dataclass(frozen=True)
class LaneletMap:
    """A whole map, placed in dataset metres.

    ``routed_successors``: for each lanelet id, the ids lanelet2's routing graph (German vehicle
    rules, no lane changes) says can follow it; None where the routing graph could not be built.
    """

    path: Path
    lanelets: tuple[MapLanelet, ...]
    lines: tuple[MapLine, ...]
    projection: MapProjection
    routed_successors: Mapping[int, tuple[int, ...]] | None = None

    @property
    def vehicle_lanelets(self) -> tuple[MapLanelet, ...]:
        """The lanelets cars drive on."""
        return tuple(lanelet for lanelet in self.lanelets if lanelet.for_vehicles)

    def bounds_m(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of every line."""
        points = np.concatenate([line.points_m for line in self.lines]) if self.lines else np.zeros((1, 2))
        return float(points[:, 0].min()), float(points[:, 1].min()), float(points[:, 0].max()), float(points[:, 1].max())


def check_map_xml(path: Path) -> None:
    """One sentence for a file that is not a lanelet2 map: missing, too large, not XML, not OSM,
    no lanelets, or a lanelet without exactly one left and one right way."""
    if not path.is_file():
        raise MapError(f"Map file {path} does not exist (expected a lanelet2 OSM file).")
    size = path.stat().st_size
    if size > MAX_MAP_BYTES:
        raise MapError(f"{path.name}: the file has {size:,} bytes (a map may have at most {MAX_MAP_BYTES:,}).")
    try:
        # The standard library's parser resolves no external entities, and its expat refuses
        # exponential entity expansion.
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as error:
        line, column = error.position
        if "amplification" in str(error) or "entity" in str(error).lower():
            raise MapError(
                f"{path.name}: refused, its XML entities expand without bound (line {line}, column {column}; a lanelet2 map "
                "declares no entities)."
            ) from None
        raise MapError(f"{path.name}: not an XML file (line {line}, column {column}; expected a lanelet2 OSM map).") from None
    if root.tag != "osm":
        raise MapError(f"{path.name}: the XML's root element is <{root.tag}> (expected <osm>, a lanelet2 map).")
    lanelets = [rel for rel in root.iter("relation") if any(t.get("k") == "type" and t.get("v") == "lanelet" for t in rel.iter("tag"))]
    if not lanelets:
        raise MapError(f"{path.name}: no lanelets (expected relations tagged type=lanelet).")
    ways = {way.get("id") for way in root.iter("way")}
    for relation in lanelets:
        for role in ("left", "right"):
            members = [m for m in relation.iter("member") if m.get("role") == role and m.get("type") == "way"]
            if len(members) != 1:
                raise MapError(
                    f"{path.name}: lanelet {relation.get('id')} has {len(members)} '{role}' bound(s) (expected exactly one way with role {role})."
                )
            if members[0].get("ref") not in ways:
                raise MapError(
                    f"{path.name}: lanelet {relation.get('id')}'s {role} bound, way {members[0].get('ref')}, is not in the file."
                )


def _points(linestring: Any, shift: np.ndarray) -> np.ndarray:
    return np.asarray(np.array([(point.x, point.y) for point in linestring], dtype=float).reshape(-1, 2) - shift)


def routed_successors(loaded: Any) -> dict[int, tuple[int, ...]] | None:
    """Each lanelet's followers by lanelet2's routing graph (vehicle rules), by id; None when the
    graph cannot be built from the map (the geometric join then stands alone)."""
    from lanelet2 import routing, traffic_rules

    try:
        rules = traffic_rules.create(traffic_rules.Locations.Germany, traffic_rules.Participants.Vehicle)
        graph = routing.RoutingGraph(loaded, rules)
        # An inverted follower is a two-way lanelet driven against its drawing: not a successor of ours.
        return {
            int(lanelet.id): tuple(sorted({int(nxt.id) for nxt in graph.following(lanelet, False) if not nxt.inverted()}))
            for lanelet in loaded.laneletLayer
        }
    except (RuntimeError, ValueError):
        return None


def load_lanelet_map(path: Path | str, projection: MapProjection) -> LaneletMap:
    """Read a lanelet2 OSM map and place it in dataset metres; MapError with one sentence otherwise."""
    path = Path(path)
    check_map_xml(path)
    import lanelet2

    try:
        loaded = lanelet2.io.load(str(path), projection.projector())
    except RuntimeError as error:
        detail = next((line.strip(" \t-") for line in str(error).splitlines()[1:] if line.strip()), str(error).strip())
        raise MapError(f"{path.name}: lanelet2 cannot read the map ({detail}).") from None
    shift = projection.shift_m
    lanelets = tuple(
        MapLanelet(
            id=int(lanelet.id),
            left_m=_points(lanelet.leftBound, shift),
            right_m=_points(lanelet.rightBound, shift),
            centre_m=_points(lanelet.centerline, shift),
            left_id=int(lanelet.leftBound.id),
            right_id=int(lanelet.rightBound.id),
            tags={str(k): str(v) for k, v in lanelet.attributes.items()},
        )
        for lanelet in loaded.laneletLayer
    )
    lines = tuple(
        MapLine(id=int(line.id), points_m=_points(line, shift), tags={str(k): str(v) for k, v in line.attributes.items()})
        for line in loaded.lineStringLayer
    )
    if not any(len(lanelet.centre_m) >= 2 for lanelet in lanelets):
        raise MapError(f"{path.name}: no lanelet has bounds with points (expected ways of at least two nodes).")
    return LaneletMap(
        path=path,
        lanelets=tuple(sorted(lanelets, key=lambda item: item.id)),
        lines=lines,
        projection=projection,
        routed_successors=routed_successors(loaded),
    )
