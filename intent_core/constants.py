"""Constants of the inD dataset family and of the labelling contracts.

Each dataset fact lives here once; every other module imports it from here.
"""

from __future__ import annotations

from typing import Final

IND_FRAME_RATE_HZ: Final[float] = 25.0
"""inD's nominal frame rate; the authoritative value is each recording's ``frameRate``."""

IND_BACKGROUND_SCALE_DOWN: Final[float] = 12.0
"""Scale-down factor of the official inD background images against ``orthoPxToMeter``."""

CLASS_CAR: Final[str] = "car"
CLASS_TRUCK_BUS: Final[str] = "truck_bus"
CLASS_PEDESTRIAN: Final[str] = "pedestrian"
CLASS_BICYCLE: Final[str] = "bicycle"
IND_CLASSES: Final[tuple[str, ...]] = (CLASS_CAR, CLASS_TRUCK_BUS, CLASS_PEDESTRIAN, CLASS_BICYCLE)
VRU_CLASSES: Final[frozenset[str]] = frozenset({CLASS_PEDESTRIAN, CLASS_BICYCLE})

MANEUVER_STRAIGHT: Final[str] = "straight"
MANEUVER_LEFT: Final[str] = "left"
MANEUVER_RIGHT: Final[str] = "right"
MANEUVER_U_TURN: Final[str] = "u_turn"
MANEUVER_UNKNOWN: Final[str] = "unknown"
MANEUVERS: Final[tuple[str, ...]] = (
    MANEUVER_STRAIGHT,
    MANEUVER_LEFT,
    MANEUVER_RIGHT,
    MANEUVER_U_TURN,
    MANEUVER_UNKNOWN,
)

ROAD_UNKNOWN: Final[str] = "unknown"
ROAD_OVERLAP_SEPARATOR: Final[str] = "|"

EXCLUDED_NONE: Final[str] = ""
EXCLUDED_PEDESTRIAN: Final[str] = "pedestrian"
EXCLUDED_BICYCLE: Final[str] = "bicycle"
EXCLUDED_STATIONARY: Final[str] = "stationary"

STRAIGHT_MAX_ABS_TURN_DEG: Final[float] = 45.0
"""Heading change up to this (inclusive) counts as straight."""
U_TURN_MIN_ABS_TURN_DEG: Final[float] = 135.0
"""Heading change from this (inclusive) counts as a u-turn."""
