"""Background images of the sample locations, drawn at inD's background pixel scale."""

from __future__ import annotations

import math
from pathlib import Path as FilePath
from typing import Final

import numpy as np
from PIL import Image, ImageDraw

from intent_core.background import meters_to_background_px
from intent_core.sample.geometry import Location, _arc_bezier, left_normal, unit
from intent_core.sample.traffic import parking_lateral_m, parking_spots

SUPERSAMPLING: Final[int] = 2
GRASS_RGB: Final[tuple[int, int, int]] = (96, 116, 82)
SIDEWALK_RGB: Final[tuple[int, int, int]] = (172, 169, 160)
ASPHALT_RGB: Final[tuple[int, int, int]] = (72, 74, 78)
PARKING_RGB: Final[tuple[int, int, int]] = (86, 88, 92)
MARKING_RGB: Final[tuple[int, int, int]] = (236, 236, 232)
TREE_RGB: Final[tuple[int, int, int]] = (58, 84, 52)
SIDEWALK_WIDTH_M: Final[float] = 3.4
MARKING_WIDTH_M: Final[float] = 0.15


class _Canvas:
    def __init__(self, location: Location) -> None:
        self.location = location
        m_per_px = location.background_m_per_px
        self.size_px = (int(math.ceil(location.view_width_m / m_per_px)), int(math.ceil(location.view_height_m / m_per_px)))
        big = (self.size_px[0] * SUPERSAMPLING, self.size_px[1] * SUPERSAMPLING)
        self.image = Image.new("RGB", big, GRASS_RGB)
        self.draw = ImageDraw.Draw(self.image)

    def px(self, points_m: np.ndarray) -> list[tuple[float, float]]:
        points = np.atleast_2d(points_m)
        u, v = meters_to_background_px(points[:, 0], points[:, 1], self.location.background_m_per_px)
        return [(float(a) * SUPERSAMPLING, float(b) * SUPERSAMPLING) for a, b in zip(u, v, strict=True)]

    def polygon(self, points_m: np.ndarray, fill: tuple[int, int, int]) -> None:
        self.draw.polygon(self.px(points_m), fill=fill)

    def disk(self, center_m: np.ndarray, radius_m: float, fill: tuple[int, int, int]) -> None:
        ((u, v),) = self.px(center_m)
        r = radius_m / self.location.background_m_per_px * SUPERSAMPLING
        self.draw.ellipse([u - r, v - r, u + r, v + r], fill=fill)

    def strip(self, start_m: np.ndarray, end_m: np.ndarray, width_m: float, fill: tuple[int, int, int]) -> None:
        """A rectangle of ``width_m`` centred on the segment start -> end."""
        direction = (end_m - start_m) / max(float(np.linalg.norm(end_m - start_m)), 1e-9)
        half = left_normal(direction) * width_m / 2
        self.polygon(np.array([start_m + half, end_m + half, end_m - half, start_m - half]), fill)

    def finish(self) -> Image.Image:
        return self.image.resize(self.size_px, Image.Resampling.LANCZOS)


def _arm_frame(location: Location, angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    direction = unit(angle_deg)
    return direction, left_normal(direction)


def render_background(location: Location) -> Image.Image:
    """The orthophoto stand-in: sidewalks, asphalt, lane markings, stop lines, crosswalks, bays."""
    canvas = _Canvas(location)
    center = location.center
    half_road = location.lane_width_m
    radius = location.junction_radius_m
    arms = sorted(location.arms, key=lambda arm: arm.angle_deg % 360)

    def edge(arm_angle: float, distance: float, lateral: float) -> np.ndarray:
        direction, normal = _arm_frame(location, arm_angle)
        return center + distance * direction + lateral * normal

    def junction_outline(lateral: float) -> np.ndarray:
        """Polygon through each arm's edges at the junction and kerb arcs between neighbours."""
        points: list[np.ndarray] = []
        for index, arm in enumerate(arms):
            following = arms[(index + 1) % len(arms)]
            right_edge = edge(arm.angle_deg, radius, -lateral)
            left_edge = edge(arm.angle_deg, radius, lateral)
            points += [edge(arm.angle_deg, radius + 1.0, -lateral), right_edge, left_edge, edge(arm.angle_deg, radius + 1.0, lateral)]
            next_right = edge(following.angle_deg, radius, -lateral)
            arc = _arc_bezier(left_edge, -unit(arm.angle_deg), next_right, unit(following.angle_deg))
            points += list(arc[1:-1])
        return np.array(points)

    # Sidewalks under everything, from the centre out so that neighbouring arms' sidewalks meet;
    # the asphalt goes on top.
    sidewalk_lateral = half_road + SIDEWALK_WIDTH_M
    for arm in arms:
        far = location.arm_length_m(arm) + 10.0
        canvas.strip(edge(arm.angle_deg, 0.0, 0.0), edge(arm.angle_deg, far, 0.0), 2 * sidewalk_lateral, SIDEWALK_RGB)

    # Parking bays cut into the outbound sidewalk.
    bay_lateral = parking_lateral_m(location)
    for arm, distance in parking_spots(location):
        direction = unit(arm.angle_deg)
        middle = location.lane_point(arm, distance, False, bay_lateral)
        canvas.strip(middle - 3.1 * direction, middle + 3.1 * direction, 2.4, PARKING_RGB)

    for arm in arms:
        far = location.arm_length_m(arm) + 10.0
        canvas.strip(edge(arm.angle_deg, radius - 1.0, 0.0), edge(arm.angle_deg, far, 0.0), 2 * half_road, ASPHALT_RGB)
    canvas.polygon(junction_outline(half_road), ASPHALT_RGB)
    if location.is_roundabout:
        # The central island: a kerb ring round grass, inside the ring lane's inner edge.
        island_m = location.ring_radius_m - location.lane_width_m / 2 - 0.3
        canvas.disk(center, island_m, SIDEWALK_RGB)
        canvas.disk(center, island_m - 1.0, GRASS_RGB)
        canvas.disk(center, min(3.0, island_m / 3), TREE_RGB)

    crossing = location.crosswalk_m
    stop_line = location.stop_line_m
    for arm in arms:
        far = location.arm_length_m(arm) + 10.0
        for side in (-1.0, 1.0):  # edge lines
            lateral = side * (half_road - 0.3)
            canvas.strip(edge(arm.angle_deg, crossing + 2.2, lateral), edge(arm.angle_deg, far, lateral), MARKING_WIDTH_M, MARKING_RGB)
        canvas.strip(edge(arm.angle_deg, stop_line, 0.0), edge(arm.angle_deg, stop_line + 12.0, 0.0), MARKING_WIDTH_M, MARKING_RGB)
        distance = stop_line + 14.0
        while distance < far:  # dashed centre line
            canvas.strip(edge(arm.angle_deg, distance, 0.0), edge(arm.angle_deg, distance + 3.0, 0.0), MARKING_WIDTH_M, MARKING_RGB)
            distance += 9.0
        # Stop line across the inbound lane, just before the crosswalk.
        canvas.strip(edge(arm.angle_deg, stop_line, 0.1), edge(arm.angle_deg, stop_line, half_road - 0.2), 0.45, MARKING_RGB)
        # Zebra crossing: stripes along the road direction, across the whole width.
        lateral = -half_road + 0.5
        while lateral < half_road - 0.3:
            canvas.strip(edge(arm.angle_deg, crossing - 2.0, lateral), edge(arm.angle_deg, crossing + 2.0, lateral), 0.5, MARKING_RGB)
            lateral += 1.0
        # Trees along the sidewalks.
        tree_distance = crossing + 9.0
        while tree_distance < far - 4.0:
            for side in (-1.0, 1.0):
                canvas.disk(edge(arm.angle_deg, tree_distance, side * (sidewalk_lateral + 2.2)), 2.0, TREE_RGB)
            tree_distance += 12.0
    return canvas.finish()


def write_background(location: Location, path: FilePath) -> None:
    """Draw a location's background image and write it as PNG."""
    render_background(location).save(path, format="PNG", optimize=True)
