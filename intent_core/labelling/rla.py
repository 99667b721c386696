"""RLA, the road labelling algorithm (paper II-B): which road each row is on.

A row is on a road when the road's polygon contains (xCenter, yCenter) and the road's heading
range contains the heading.

Two exact implementations:

- :func:`road_membership`, the reference: per road, a heading and bounding-box prefilter over all
  rows, then shapely's ``contains_xy`` on the prepared polygon for the candidates.
- :class:`CompiledRoadmap`, the fast path used by :func:`label_roads`: each polygon is rasterised
  once into grid cells that lie wholly inside it or touch its boundary, and each heading range into
  1-degree bins wholly inside or cut by a bound. A row then costs a few array look-ups that yield a
  bitmask of roads; only rows in a boundary cell or bin are decided by the exact test.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from typing import Final

import numpy as np
import pandas as pd
import shapely

from intent_core.constants import ROAD_OVERLAP_SEPARATOR, ROAD_UNKNOWN
from intent_core.roadmap import Roadmap

NO_UNIQUE_ROAD: Final[int] = -1
_MAX_BITMASK_ROADS: Final[int] = 63
GRID_CELL_M: Final[float] = 0.5
MAX_GRID_CELLS: Final[int] = 4_000_000
HEADING_BINS: Final[int] = 360


@dataclass(frozen=True)
class RoadLabels:
    """RLA's result for N rows of a roadmap with R roads.

    ``road``: the label per row (road id, ``a|b`` in roadmap order for overlaps, or ``unknown``),
    a categorical Series of length N. ``unique_road``: int16 (N,), the index of the only matching
    road, or NO_UNIQUE_ROAD when none or several match.
    """

    road: pd.Series
    unique_road: np.ndarray
    road_ids: tuple[str, ...]


def road_membership(x_m: np.ndarray, y_m: np.ndarray, heading_deg: np.ndarray, roadmap: Roadmap) -> np.ndarray:
    """Boolean (N, R): row n lies on road r (polygon and heading range both contain it)."""
    x_m, y_m = np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float)
    heading = np.mod(np.asarray(heading_deg, dtype=float), 360.0)
    member = np.zeros((len(x_m), len(roadmap.roads)), dtype=bool)
    for index, road in enumerate(roadmap.roads):
        polygon = road.shape
        shapely.prepare(polygon)
        min_x, min_y, max_x, max_y = polygon.bounds
        candidates = road.heading.contains(heading)
        candidates &= (x_m >= min_x) & (x_m <= max_x)
        candidates &= (y_m >= min_y) & (y_m <= max_y)
        rows = np.flatnonzero(candidates)
        if rows.size:
            member[rows[shapely.contains_xy(polygon, x_m[rows], y_m[rows])], index] = True
    return member


@lru_cache(maxsize=256)
def _road_cells(polygon_points: tuple[tuple[float, ...], ...], grid: tuple[float, float, float, int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The grid cells (flat indices) wholly inside one road's polygon, and those on its edge.

    ``grid`` is (origin x, origin y, cell size in m, cells along x, cells along y)."""
    origin, cell_m, shape = np.array(grid[:2]), grid[2], np.array(grid[3:])
    polygon = shapely.Polygon(polygon_points)
    shapely.prepare(polygon)
    road_bounds = np.array(polygon.bounds)
    lo = np.floor((road_bounds[:2] - origin) / cell_m).astype(int)
    hi = np.minimum(np.floor((road_bounds[2:] - origin) / cell_m).astype(int), shape - 1)
    ix, iy = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij")
    ix, iy = ix.ravel(), iy.ravel()  # type: ignore[assignment]
    x0, y0 = origin[0] + ix * cell_m, origin[1] + iy * cell_m
    boxes = shapely.box(x0, y0, x0 + cell_m, y0 + cell_m)
    # A closed cell inside the interior holds only contained points; a cell that does not meet
    # the polygon holds none; every other cell needs the exact test.
    full = shapely.contains_properly(polygon, boxes)
    touched = shapely.intersects(polygon, boxes)
    flat = ix * int(shape[1]) + iy
    return flat[full], flat[touched & ~full]


def _mask_dtype(road_count: int) -> type[np.unsignedinteger]:
    for dtype, bits in ((np.uint8, 8), (np.uint16, 16), (np.uint32, 32)):
        if road_count <= bits:
            return dtype
    return np.uint64


class CompiledRoadmap:
    """Lookup tables of a roadmap for fast, exact RLA (at most 63 roads)."""

    def __init__(self, roadmap: Roadmap) -> None:
        roads = roadmap.roads
        if len(roads) > _MAX_BITMASK_ROADS:
            raise ValueError(f"CompiledRoadmap holds at most {_MAX_BITMASK_ROADS} roads, got {len(roads)}")
        self.roads = roads
        self.dtype = _mask_dtype(len(roads))
        self.polygons = [road.shape for road in roads]
        for polygon in self.polygons:
            shapely.prepare(polygon)
        bounds = np.array([polygon.bounds for polygon in self.polygons]) if roads else np.zeros((0, 4))
        self.origin = bounds[:, :2].min(axis=0) if roads else np.zeros(2)
        extent = (bounds[:, 2:].max(axis=0) - self.origin) if roads else np.zeros(2)
        self.cell_m = max(GRID_CELL_M, float(np.sqrt(max(extent[0] * extent[1], 1.0) / MAX_GRID_CELLS)))
        self.shape = (np.floor(extent / self.cell_m).astype(int) + 1) if roads else np.ones(2, dtype=int)
        cells = int(self.shape[0] * self.shape[1])
        self.outside_cell = cells
        self.cell_full = np.zeros(cells + 1, dtype=self.dtype)
        self.cell_edge = np.zeros(cells + 1, dtype=self.dtype)
        grid = (float(self.origin[0]), float(self.origin[1]), self.cell_m, int(self.shape[0]), int(self.shape[1]))
        for index, road in enumerate(roads):
            bit = self.dtype(1 << index)
            # Per road and grid, cached: an Apply that changes one road's heading range or polygon
            # rasterises only that road again.
            full, edge = _road_cells(tuple(tuple(point) for point in road.polygon), grid)
            self.cell_full[full] |= bit
            self.cell_edge[edge] |= bit
        # Heading bins [b, b + 1); an extra last bin catches the rare heading that wraps to 360.0.
        self.heading_full = np.zeros(HEADING_BINS + 1, dtype=self.dtype)
        self.heading_edge = np.zeros(HEADING_BINS + 1, dtype=self.dtype)
        starts = np.arange(HEADING_BINS, dtype=float)
        for index, road in enumerate(roads):
            bit = self.dtype(1 << index)
            full, none = _heading_bin_classes(road.heading.lo_deg, road.heading.hi_deg, road.heading.width_deg, starts)
            self.heading_full[:HEADING_BINS][full] |= bit
            self.heading_edge[:HEADING_BINS][~full & ~none] |= bit
            self.heading_edge[HEADING_BINS] |= bit

    def masks(self, x_m: np.ndarray, y_m: np.ndarray, heading_deg: np.ndarray) -> np.ndarray:
        """Bitmask (N,) of the roads each row lies on: bit r set for road r."""
        x_m, y_m = np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float)
        heading = np.asarray(heading_deg, dtype=float)
        count = len(x_m)
        if not self.roads or count == 0:
            return np.zeros(count, dtype=self.dtype)
        scale = 1.0 / self.cell_m
        fx = (x_m - self.origin[0]) * scale
        fy = (y_m - self.origin[1]) * scale
        in_grid = (fx >= 0) & (fx < self.shape[0]) & (fy >= 0) & (fy < self.shape[1])
        # Truncation equals floor on the non-negative values that are in the grid; rows outside the
        # grid (and NaN) read the last, empty cell.
        with np.errstate(invalid="ignore", over="ignore"):
            flat = fx.astype(np.int32) * np.int32(self.shape[1]) + fy.astype(np.int32)
            bins = heading.astype(np.int32)
        flat[~in_grid] = self.outside_cell
        spatial_full, spatial_edge = self.cell_full[flat], self.cell_edge[flat]
        # Headings outside [0, 360) (and NaN) go to the last bin, which sends them to the exact test.
        bins[~((heading >= 0.0) & (heading < 360.0))] = HEADING_BINS
        heading_full, heading_edge = self.heading_full[bins], self.heading_edge[bins]
        sure = spatial_full & heading_full
        unsure = (spatial_full | spatial_edge) & (heading_full | heading_edge) & ~sure
        rows = np.flatnonzero(unsure)
        if rows.size:
            pending = unsure[rows]
            for index, (road, polygon) in enumerate(zip(self.roads, self.polygons, strict=True)):
                bit = self.dtype(1 << index)
                candidates = rows[(pending & bit) != 0]
                if candidates.size == 0:
                    continue
                hit = road.heading.contains(heading[candidates]) & shapely.contains_xy(polygon, x_m[candidates], y_m[candidates])
                sure[candidates[hit]] |= bit
        return np.asarray(sure)


def _heading_bin_classes(lo: float, hi: float, width: float, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For bins [b, b + 1): wholly inside the inclusive range, and wholly outside it."""
    if width >= 360.0:
        return np.ones(len(starts), dtype=bool), np.zeros(len(starts), dtype=bool)
    lo, hi = lo % 360.0, hi % 360.0
    ends = starts + 1.0
    if lo <= hi:
        return (starts >= lo) & (ends <= hi), (ends <= lo) | (starts > hi)
    return (starts >= lo) | (ends <= hi), (ends <= lo) & (starts > hi)


def _roads_key(roadmap: Roadmap) -> str:
    return json.dumps([[road.id, road.polygon, road.heading.to_list()] for road in roadmap.roads])


@lru_cache(maxsize=16)
def _compiled_for(key: str) -> CompiledRoadmap:
    roads = [
        {"id": road_id, "polygon": [list(point) for point in polygon], "heading": heading} for road_id, polygon, heading in json.loads(key)
    ]
    return CompiledRoadmap(Roadmap.from_dict({"format": "intent-roadmap/1", "locationId": 0, "roads": roads}))


def compile_roadmap(roadmap: Roadmap) -> CompiledRoadmap:
    """The lookup tables of a roadmap, cached by the roads' content."""
    return _compiled_for(_roads_key(roadmap))


def _labels_from_combos(combos: np.ndarray, inverse: np.ndarray, road_ids: tuple[str, ...], index: pd.Index) -> RoadLabels:
    """Labels from the distinct road combinations (K, R) and each row's combination (N,)."""
    names = [ROAD_OVERLAP_SEPARATOR.join(road_ids[i] for i in np.flatnonzero(combo)) or ROAD_UNKNOWN for combo in combos]
    only_road = combos.argmax(axis=1) if combos.shape[1] else np.zeros(len(combos), dtype=int)
    unique_of_combo = np.where(combos.sum(axis=1) == 1, only_road, NO_UNIQUE_ROAD).astype(np.int16)
    # Categories are distinct: "unknown" can only come from the empty combination.
    road = pd.Series(pd.Categorical.from_codes(inverse.astype(np.int32), categories=names), index=index, name="road")
    return RoadLabels(road=road, unique_road=unique_of_combo[inverse] if len(inverse) else np.zeros(0, np.int16), road_ids=road_ids)


def _labels_from_masks(masks: np.ndarray, road_ids: tuple[str, ...], index: pd.Index) -> RoadLabels:
    inverse, distinct = pd.factorize(masks, sort=True)
    bits = np.arange(len(road_ids), dtype=np.uint64)
    combos = ((np.asarray(distinct, dtype=np.uint64)[:, None] >> bits[None, :]) & np.uint64(1)).astype(bool)
    return _labels_from_combos(combos, inverse, road_ids, index)


def label_roads(tracks: pd.DataFrame, roadmap: Roadmap) -> RoadLabels:
    """RLA over all rows of ``tracks`` (columns xCenter, yCenter, heading)."""
    road_ids = tuple(roadmap.road_ids)
    if len(road_ids) <= _MAX_BITMASK_ROADS:
        masks = compile_roadmap(roadmap).masks(tracks["xCenter"].to_numpy(), tracks["yCenter"].to_numpy(), tracks["heading"].to_numpy())
        return _labels_from_masks(masks, road_ids, tracks.index)
    return label_roads_reference(tracks, roadmap)


def label_roads_reference(tracks: pd.DataFrame, roadmap: Roadmap) -> RoadLabels:
    """RLA through :func:`road_membership`: the same result as :func:`label_roads`, any road count."""
    member = road_membership(tracks["xCenter"].to_numpy(), tracks["yCenter"].to_numpy(), tracks["heading"].to_numpy(), roadmap)
    combos, inverse = np.unique(member, axis=0, return_inverse=True)
    return _labels_from_combos(combos, inverse.ravel(), tuple(roadmap.road_ids), tracks.index)
