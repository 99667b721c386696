"""The same junction's roadmap drawn another way: what a model meets at a junction whose roads
someone else drew (#28). RLA labels every variation the same (the headings tell the directions
apart), so only the inputs that read the roads' geometry can change.

- :func:`moved`: every polygon off by a few decimetres, as a hand-drawn road is against the lanes;
- :func:`one_polygon_per_arm`: each arm's two directions drawn as one polygon (the hull of both),
  as the paper's boxes per road were.
"""

from __future__ import annotations

from dataclasses import replace

import shapely
from shapely.geometry import Polygon

from intent_core.roadmap import Roadmap


def moved(roadmap: Roadmap, shift_m: tuple[float, float]) -> Roadmap:
    """``roadmap`` with every polygon moved by ``shift_m`` (x, y) and the headings kept."""
    roads = [replace(road, polygon=tuple((x + shift_m[0], y + shift_m[1]) for x, y in road.polygon)) for road in roadmap.roads]
    return replace(roadmap, roads=roads)


def arm_of(road_id: str) -> str:
    """The arm a road belongs to by the usual naming, ``<arm>_in`` / ``<arm>_out``."""
    return road_id.rsplit("_", 1)[0]


def one_polygon_per_arm(roadmap: Roadmap) -> Roadmap:
    """``roadmap`` with each arm's roads (:func:`arm_of`) all on the convex hull of their polygons."""
    polygons: dict[str, list[Polygon]] = {}
    for road in roadmap.roads:
        polygons.setdefault(arm_of(road.id), []).append(Polygon(road.polygon))
    hulls = {arm: shapely.union_all(shapes).convex_hull for arm, shapes in polygons.items()}
    roads = [replace(road, polygon=tuple(hulls[arm_of(road.id)].exterior.coords)[:-1]) for road in roadmap.roads]
    return replace(roadmap, roads=roads)
