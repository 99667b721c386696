"""Pure helpers of the road editor: lasso paths to polygons and the forms' keys (the edits are
:class:`~intent_core.roadmap.Roadmap` methods)."""

from __future__ import annotations

from typing import Any, Final

import shapely

from intent_core.roadmap import Roadmap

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
    """A roadmap of a location without roads, as the editor's working dict."""
    return Roadmap.empty(location_id).to_dict()
