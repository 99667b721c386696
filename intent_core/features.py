"""Named feature sets of the model (paper II-C), each a fixed, ordered list of inD columns."""

from __future__ import annotations

from typing import Final

from intent_core.constants import MANEUVER_LEFT, MANEUVER_RIGHT, MANEUVER_STRAIGHT

CLASS_NAMES: Final[tuple[str, ...]] = (MANEUVER_STRAIGHT, MANEUVER_LEFT, MANEUVER_RIGHT)
"""The model's classes, in output order."""

_BASE_5: Final[tuple[str, ...]] = ("xCenter", "yCenter", "heading", "xVelocity", "yVelocity")
_ACCEL: Final[tuple[str, ...]] = ("xAcceleration", "yAcceleration")
_LON_LAT: Final[tuple[str, ...]] = ("lonVelocity", "latVelocity", "lonAcceleration", "latAcceleration")
_SIZE: Final[tuple[str, ...]] = ("length", "width")

FEATURE_SETS: Final[dict[str, tuple[str, ...]]] = {
    "5": _BASE_5,
    "7": _BASE_5 + _ACCEL,
    "11": _BASE_5 + _ACCEL + _LON_LAT,
    "13": _BASE_5 + _ACCEL + _LON_LAT + _SIZE,
}
DEFAULT_FEATURE_SET: Final[str] = "11"


def feature_columns(feature_set: str | int) -> tuple[str, ...]:
    """The inD columns of a feature set ("5", "7", "11" or "13"), in model input order."""
    key = str(feature_set)
    if key not in FEATURE_SETS:
        raise ValueError(f"Unknown feature set {feature_set!r} (expected one of {', '.join(FEATURE_SETS)}).")
    return FEATURE_SETS[key]
