"""A background image drawn from a lanelet2 map, for recordings that ship no orthophoto (INTERACTION).

Lanes are asphalt, crosswalks paler; kerbs and road borders dark lines; lane markings white (solid
or dashed as tagged); virtual lines are not drawn. The scale is MAP_M_PER_PX, coarser only for a
map too wide for MAX_MAP_IMAGE_PX.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
from PIL import Image, ImageDraw

from intent_core.background import meters_to_background_px
from intent_core.maps.lanelet_map import LaneletMap

MAP_M_PER_PX: Final[float] = 0.1
"""Metres per pixel of a drawn map."""
MAX_MAP_IMAGE_PX: Final[int] = 4000
"""Longest side of a drawn map; a larger map is drawn coarser than MAP_M_PER_PX."""
MAP_MARGIN_M: Final[float] = 5.0
SUPERSAMPLING: Final[int] = 2
GROUND_RGB: Final[tuple[int, int, int]] = (96, 116, 82)
ASPHALT_RGB: Final[tuple[int, int, int]] = (72, 74, 78)
CROSSWALK_RGB: Final[tuple[int, int, int]] = (150, 150, 146)
KERB_RGB: Final[tuple[int, int, int]] = (30, 30, 30)
MARKING_RGB: Final[tuple[int, int, int]] = (236, 236, 232)
KERB_TYPES: Final[frozenset[str]] = frozenset({"curbstone", "road_border", "guard_rail", "fence", "wall"})
MARKING_TYPES: Final[frozenset[str]] = frozenset({"line_thin", "line_thick", "stop_line", "zebra_marking"})
KERB_WIDTH_M: Final[float] = 0.3
MARKING_WIDTH_M: Final[float] = 0.15
DASH_M: Final[tuple[float, float]] = (3.0, 6.0)
"""A dashed line: 3 m drawn, 6 m gap."""


@dataclass(frozen=True)
class DrawnMap:
    """A drawn map and where it lies: ``origin_m`` is the dataset position of its top-left pixel."""

    image: Image.Image
    m_per_px: float
    origin_m: tuple[float, float]


def _dashes(points: np.ndarray) -> list[np.ndarray]:
    """The drawn pieces of a dashed polyline (N, 2)."""
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    if arc[-1] <= 0:
        return []
    period = sum(DASH_M)
    pieces = []
    start = 0.0
    while start < arc[-1]:
        end = min(start + DASH_M[0], arc[-1])
        at = np.linspace(start, end, 4)
        pieces.append(np.stack([np.interp(at, arc, points[:, 0]), np.interp(at, arc, points[:, 1])], axis=1))
        start += period
    return pieces


def draw_lanelet_map(lanelet_map: LaneletMap, m_per_px: float = MAP_M_PER_PX) -> DrawnMap:
    """The map's lanes, kerbs and markings as an RGB image, with its placement."""
    x_min, y_min, x_max, y_max = lanelet_map.bounds_m()
    x_min, y_min, x_max, y_max = x_min - MAP_MARGIN_M, y_min - MAP_MARGIN_M, x_max + MAP_MARGIN_M, y_max + MAP_MARGIN_M
    m_per_px = max(m_per_px, max(x_max - x_min, y_max - y_min) / MAX_MAP_IMAGE_PX)
    size = (int(math.ceil((x_max - x_min) / m_per_px)), int(math.ceil((y_max - y_min) / m_per_px)))
    origin = (x_min, y_max)
    image = Image.new("RGB", (size[0] * SUPERSAMPLING, size[1] * SUPERSAMPLING), GROUND_RGB)
    draw = ImageDraw.Draw(image)

    def px(points: np.ndarray) -> list[tuple[float, float]]:
        u, v = meters_to_background_px(points[:, 0], points[:, 1], m_per_px, origin)
        return list(zip((u * SUPERSAMPLING).tolist(), (v * SUPERSAMPLING).tolist(), strict=True))

    def width_px(width_m: float) -> int:
        return max(1, round(width_m / m_per_px * SUPERSAMPLING))

    for lanelet in sorted(lanelet_map.lanelets, key=lambda item: not item.for_vehicles):
        ring = np.concatenate([lanelet.left_m, lanelet.right_m[::-1]])
        if len(ring) >= 3:
            draw.polygon(px(ring), fill=ASPHALT_RGB if lanelet.for_vehicles else CROSSWALK_RGB)
    for line in lanelet_map.lines:
        if len(line.points_m) < 2:
            continue
        if line.kind in KERB_TYPES:
            draw.line(px(line.points_m), fill=KERB_RGB, width=width_px(KERB_WIDTH_M), joint="curve")
        elif line.kind in MARKING_TYPES:
            width = width_px(0.4 if line.kind == "stop_line" else MARKING_WIDTH_M)
            pieces = _dashes(line.points_m) if line.tags.get("subtype") == "dashed" else [line.points_m]
            for piece in pieces:
                draw.line(px(piece), fill=MARKING_RGB, width=width, joint="curve")
    return DrawnMap(image=image.resize(size, Image.Resampling.LANCZOS), m_per_px=m_per_px, origin_m=origin)
