"""Write lanelet2 OSM maps with the ``lanelet2`` package (the sample generator's map fixtures)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

import numpy as np

from intent_core.maps.lanelet_map import MapProjection

FIRST_ID: Final[int] = 1000


@dataclass(frozen=True)
class LineDraft:
    """A linestring to write: ``points_m`` (N, 2) in dataset metres, and its OSM tags."""

    key: str
    points_m: np.ndarray
    tags: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class LaneletDraft:
    """A lanelet to write, its bounds named by their lines' keys; an inverted bound runs backwards
    (two lanes sharing their centre line, as real maps do)."""

    left: str
    right: str
    tags: dict[str, str] = field(default_factory=dict)
    left_inverted: bool = False
    right_inverted: bool = False


SHARED_POINT_DECIMALS: Final[int] = 3
"""With ``share_points``, line points that agree to the millimetre are one node."""


def write_lanelet_map(
    path: Path | str, lines: list[LineDraft], lanelets: list[LaneletDraft], projection: MapProjection, *, share_points: bool = False
) -> None:
    """Write the lines and lanelets as a lanelet2 OSM file, placed by ``projection``.

    ``share_points``: lines that meet at the same position share that node, as real maps draw
    consecutive lanelets, so lanelet2's routing graph links them (without it every line has nodes
    of its own and only the geometry tells what follows what).
    """
    import itertools

    import lanelet2
    from lanelet2.core import AttributeMap, Lanelet, LineString3d, Point3d
    from lanelet2.core import LaneletMap as Lanelet2Map

    # Ids from our own counter, not lanelet2's process-wide one: the same map is the same file.
    ids = itertools.count(FIRST_ID)

    def getId() -> int:
        return next(ids)

    shift = projection.shift_m
    nodes: dict[tuple[float, float], Point3d] = {}

    def point(x: float, y: float) -> Point3d:
        if not share_points:
            return Point3d(getId(), float(x + shift[0]), float(y + shift[1]), 0.0)
        key = (round(float(x), SHARED_POINT_DECIMALS), round(float(y), SHARED_POINT_DECIMALS))
        if key not in nodes:
            nodes[key] = Point3d(getId(), float(x + shift[0]), float(y + shift[1]), 0.0)
        return nodes[key]

    made: dict[str, LineString3d] = {}
    for line in lines:
        points = [point(x, y) for x, y in line.points_m]
        made[line.key] = LineString3d(getId(), points, AttributeMap(line.tags))
    lanelet_map = Lanelet2Map()
    for made_line in made.values():
        lanelet_map.add(made_line)
    for draft in lanelets:
        left = made[draft.left].invert() if draft.left_inverted else made[draft.left]
        right = made[draft.right].invert() if draft.right_inverted else made[draft.right]
        lanelet_map.add(Lanelet(getId(), left, right, AttributeMap({"type": "lanelet", **draft.tags})))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    lanelet2.io.write(str(path), lanelet_map, projection.projector())
