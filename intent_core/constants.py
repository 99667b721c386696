"""Constants of the labelling contracts (maneuvers, road labels, exclusion reasons).

Dataset facts (frame rate, background scale, class names) belong to each dataset's adapter.
"""

from __future__ import annotations

from typing import Final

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

STATUS_AUTO: Final[str] = "auto"
STATUS_ACCEPTED: Final[str] = "accepted"
STATUS_CORRECTED: Final[str] = "corrected"
STATUS_REJECTED: Final[str] = "rejected"
STATUSES: Final[tuple[str, ...]] = (STATUS_AUTO, STATUS_ACCEPTED, STATUS_CORRECTED, STATUS_REJECTED)
"""A track's review status: untouched automatic label, or a human decision."""

MOVING_MIN_SPEED_MPS: Final[float] = 1.0
"""Rows at or below this speed are not "moving" (heading histograms, coverage)."""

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

MIN_RECORDING_RATE_HZ: Final[float] = 1.0
MAX_RECORDING_RATE_HZ: Final[float] = 100.0
"""The frame rates a recording may have (drone and lidar datasets record at 10-30 Hz): a rate
outside them comes from broken timestamps, not from a recorder."""
