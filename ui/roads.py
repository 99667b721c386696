"""Pure helpers of the road editor: lasso paths to polygons, and edits of a roadmap's dict form."""

from __future__ import annotations

import copy
from typing import Any, Final

import shapely

from intent_core.roadmap import ROADMAP_FORMAT, HeadingRange, Roadmap

SIMPLIFY_TOLERANCE_M: Final[float] = 0.3
MAX_VERTICES: Final[int] = 40


def lasso_to_polygon(xs: list[float], ys: list[float]) -> list[list[float]]:
    """A lasso path as a clean polygon: valid (a crossing path becomes its largest part), simplified
    to at most MAX_VERTICES vertices, coordinates rounded to centimetres."""
    if len(xs) < 3:
        raise ValueError(f"A region needs at least 3 points, the lasso gave {len(xs)}.")
    shape = shapely.make_valid(shapely.Polygon(list(zip(xs, ys, strict=True))))
    if shape.geom_type != "Polygon":
        parts = [g for g in getattr(shape, "geoms", []) if g.geom_type == "Polygon"]
        if not parts:
            raise ValueError("The lasso encloses no area; draw a closed loop around the road.")
        shape = max(parts, key=lambda g: g.area)
    tolerance = SIMPLIFY_TOLERANCE_M
    simple = shape.simplify(tolerance)
    while len(simple.exterior.coords) - 1 > MAX_VERTICES:
        tolerance *= 1.5
        simple = shape.simplify(tolerance)
    if simple.area <= 0:
        raise ValueError("The lasso encloses no area; draw a closed loop around the road.")
    return [[round(x, 2), round(y, 2)] for x, y in list(simple.exterior.coords)[:-1]]


def region_form_key(road_id: str, version: int) -> str:
    """The key suffix of the form that edits region ``road_id`` of the working roadmap's
    ``version`` (counted up by every change to it: an edit, another roadmap, a revert, an upload),
    so a form never outlives what it was opened on: each version gets fresh boxes showing its own
    values, never ones typed on another."""
    return f"{road_id}_v{version}"


def empty_roadmap(location_id: int) -> dict[str, Any]:
    """A roadmap of a location without roads, as the editor's dict."""
    return {"format": ROADMAP_FORMAT, "locationId": location_id, "roads": [], "transitions": []}


def _checked(data: dict[str, Any]) -> dict[str, Any]:
    Roadmap.from_dict(copy.deepcopy(data), source="the edited roadmap")  # raises RoadmapError
    return data


def add_road(data: dict[str, Any], road_id: str, polygon: list[list[float]], heading: HeadingRange) -> dict[str, Any]:
    """The roadmap with a new road; RoadmapError for a bad or taken name."""
    new = copy.deepcopy(data)
    new["roads"].append({"id": road_id.strip(), "polygon": polygon, "heading": heading.to_list()})
    return _checked(new)


def update_road(data: dict[str, Any], road_id: str, **changes: Any) -> dict[str, Any]:
    """Rename (``id``) or set ``heading``; a rename follows into the transitions."""
    new = copy.deepcopy(data)
    road = next(r for r in new["roads"] if r["id"] == road_id)
    if "heading" in changes:
        road["heading"] = list(changes["heading"])
    if "id" in changes and changes["id"] != road_id:
        road["id"] = changes["id"].strip()
        for transition in new.get("transitions", []):
            for end in ("from", "to"):
                if transition[end] == road_id:
                    transition[end] = road["id"]
    return _checked(new)


def duplicate_road(data: dict[str, Any], road_id: str) -> dict[str, Any]:
    """The roadmap with a copy of a road under a free name."""
    new = copy.deepcopy(data)
    road = copy.deepcopy(next(r for r in new["roads"] if r["id"] == road_id))
    existing = {r["id"] for r in new["roads"]}
    number = 2
    while f"{road_id}_{number}" in existing:
        number += 1
    road["id"] = f"{road_id}_{number}"
    new["roads"].append(road)
    return _checked(new)


def delete_road(data: dict[str, Any], road_id: str) -> dict[str, Any]:
    """The roadmap without a road (and the transitions naming it)."""
    new = copy.deepcopy(data)
    new["roads"] = [r for r in new["roads"] if r["id"] != road_id]
    new["transitions"] = [t for t in new.get("transitions", []) if road_id not in (t["from"], t["to"])]
    return _checked(new)


def set_transition(data: dict[str, Any], entry: str, exit_: str, maneuver: str | None) -> dict[str, Any]:
    """Set (or with None remove) the override of one (entry, exit) pair."""
    new = copy.deepcopy(data)
    new["transitions"] = [t for t in new.get("transitions", []) if (t["from"], t["to"]) != (entry, exit_)]
    if maneuver is not None:
        new["transitions"].append({"from": entry, "to": exit_, "maneuver": maneuver})
    return _checked(new)
