"""Named feature sets of the model (paper II-C), each a fixed, ordered list of inD columns."""

from __future__ import annotations

from typing import Final

import numpy as np

from intent_core.constants import MANEUVER_LEFT, MANEUVER_RIGHT, MANEUVER_STRAIGHT
from intent_core.model.junction import (
    ALL_JUNCTION_COLUMNS,
    CENTRED_COLUMNS,
    ENTRY_COLUMNS,
    EXIT_PRESENCE_COLUMNS,
    JUNCTION_COLUMNS,
    TRAFFIC_COLUMNS,
)

MANEUVER_CLASSES: Final[tuple[str, ...]] = (MANEUVER_STRAIGHT, MANEUVER_LEFT, MANEUVER_RIGHT)
"""The maneuvers the model predicts, in output order (not the agent's type: see data.agents)."""
PROBABILITY_COLUMNS: Final[tuple[str, ...]] = tuple(f"p_{name}" for name in MANEUVER_CLASSES)
"""The columns of predicted probabilities, one per class (here, apart from torch, for the pages)."""

_BASE_5: Final[tuple[str, ...]] = ("xCenter", "yCenter", "heading", "xVelocity", "yVelocity")
_ACCEL: Final[tuple[str, ...]] = ("xAcceleration", "yAcceleration")
_LON_LAT: Final[tuple[str, ...]] = ("lonVelocity", "latVelocity", "lonAcceleration", "latAcceleration")
_SIZE: Final[tuple[str, ...]] = ("length", "width")

FEATURE_SETS: Final[dict[str, tuple[str, ...]]] = {
    "5": _BASE_5,
    "7": _BASE_5 + _ACCEL,
    "11": _BASE_5 + _ACCEL + _LON_LAT,
    "13": _BASE_5 + _ACCEL + _LON_LAT + _SIZE,
    "junction": _BASE_5 + _ACCEL + _LON_LAT + JUNCTION_COLUMNS,
    "entry": _BASE_5 + _ACCEL + _LON_LAT + ENTRY_COLUMNS + EXIT_PRESENCE_COLUMNS,
    "traffic": _BASE_5 + _ACCEL + _LON_LAT + ("jEntryTurn", "jEntryAlong") + TRAFFIC_COLUMNS + EXIT_PRESENCE_COLUMNS,
    "centred": _BASE_5 + _ACCEL + _LON_LAT + ("jEntryTurn",) + CENTRED_COLUMNS + EXIT_PRESENCE_COLUMNS,
}
"""``junction`` adds the junction-relative columns (see :mod:`intent_core.model.junction`), which
need the location's roadmap; its own encoding keeps only what moves with the junction. ``entry``
(the transfer preset's) keeps of them the entry road and which ways lead out: what every junction
has, without the centre, arm count and exit turns that name one (README, leave-one-location-out).
``traffic`` (the transfer preset's since 2026-12-22) is ``entry`` with the offset across the entry
road measured from the line its traffic drives instead of the polygon's axis, which moves with
how the road was drawn. ``centred`` (the transfer preset's since 2026-12-23) is ``traffic`` with
the distance along the entry road (and the stretch its traffic's line is taken from) measured to
the junction's centre instead of the polygon's inner end, which moves with where the road was
drawn to."""
DEFAULT_FEATURE_SET: Final[str] = "11"


def feature_columns(feature_set: str | int) -> tuple[str, ...]:
    """The columns of a feature set ("5", "7", "11", "13", "junction", "entry", "traffic" or "centred"), in model input order."""
    key = str(feature_set)
    if key not in FEATURE_SETS:
        raise ValueError(f"Unknown feature set {feature_set!r} (expected one of {', '.join(FEATURE_SETS)}).")
    return FEATURE_SETS[key]


ENCODING_RAW: Final[str] = "raw"
"""The columns as they are (the paper): heading in degrees, positions in the recording's frame."""
ENCODING_RELATIVE: Final[str] = "relative"
"""Heading as sin/cos (no jump at 0/360), plus the motion relative to the window's last frame in
that frame's heading (forward and lateral displacement, heading change): what a turn looks like,
the same on every arm. The absolute position stays: it carries the lane."""
ENCODING_RELATIVE_FOURIER: Final[str] = "relative_fourier"
"""``relative`` plus sin/cos of the position at wavelengths from a lane's width to a junction's:
a network reads a lane from these far more easily than from one number per axis."""
ENCODING_JUNCTION: Final[str] = "junction"
"""Nothing that changes when the junction and its tracks are moved or rotated: the absolute
position, heading and x/y velocities and accelerations are dropped, and the motion relative to the
window's last frame is added to the vehicle-frame and junction-relative columns."""
ENCODINGS: Final[tuple[str, ...]] = (ENCODING_RAW, ENCODING_RELATIVE, ENCODING_RELATIVE_FOURIER, ENCODING_JUNCTION)
FRAME_DEPENDENT_COLUMNS: Final[tuple[str, ...]] = (*_BASE_5, *_ACCEL)
"""The columns whose values change when a junction is rotated or moved (dropped by ``junction``)."""
_JUNCTION_MOTION: Final[tuple[str, ...]] = ("dHeadingToLast",)
# No displacement to the last frame here: it would be a difference of positions in the recording's
# frame, which float32 windows hold to 1e-5 m only near the origin. The junction's centre seen from
# the vehicle (jCentreFwd/Lat) already traces the path, to the same precision wherever it lies.
_RELATIVE_EXTRA: Final[tuple[str, ...]] = ("headingSin", "headingCos", "dLonToLast", "dLatToLast", "dHeadingToLast")
FOURIER_WAVELENGTHS_M: Final[tuple[float, ...]] = (3.0, 6.0, 12.0, 24.0, 48.0)
_FOURIER_EXTRA: Final[tuple[str, ...]] = tuple(
    f"{axis}{kind}{wavelength:g}m" for wavelength in FOURIER_WAVELENGTHS_M for axis in ("x", "y") for kind in ("Sin", "Cos")
)


def encoded_names(columns: tuple[str, ...], encoding: str) -> tuple[str, ...]:
    """The model's input names, in order, for the raw ``columns`` under ``encoding``."""
    if encoding == ENCODING_RAW:
        return columns
    if encoding == ENCODING_RELATIVE:
        return tuple(c for c in columns if c != "heading") + _RELATIVE_EXTRA
    if encoding == ENCODING_RELATIVE_FOURIER:
        return tuple(c for c in columns if c != "heading") + _RELATIVE_EXTRA + _FOURIER_EXTRA
    if encoding == ENCODING_JUNCTION:
        return tuple(c for c in columns if c not in FRAME_DEPENDENT_COLUMNS) + _JUNCTION_MOTION
    raise ValueError(f"Unknown encoding {encoding!r} (expected one of {', '.join(ENCODINGS)}).")


def needs_roadmap(columns: tuple[str, ...]) -> bool:
    """Whether windows of ``columns`` need the location's roadmap (junction-relative columns)."""
    return any(column in ALL_JUNCTION_COLUMNS for column in columns)


def encode_windows(features: np.ndarray, columns: tuple[str, ...], encoding: str) -> np.ndarray:
    """Model inputs (N, W, F') of raw windows (N, W, F) in dataset units; see :func:`encoded_names`."""
    if encoding == ENCODING_RAW:
        return features
    encoded_names(columns, encoding)  # validates the name
    x, y, heading = (features[:, :, columns.index(name)] for name in ("xCenter", "yCenter", "heading"))
    radians = np.radians(heading)
    last = radians[:, -1:]
    dx, dy = x - x[:, -1:], y - y[:, -1:]
    cos_last, sin_last = np.cos(last), np.sin(last)
    d_lon = dx * cos_last + dy * sin_last
    d_lat = -dx * sin_last + dy * cos_last
    d_heading = np.angle(np.exp(1j * (radians - last)))
    if encoding == ENCODING_JUNCTION:
        kept = [index for index, name in enumerate(columns) if name not in FRAME_DEPENDENT_COLUMNS]
        return np.concatenate([features[:, :, kept], d_heading[:, :, None]], axis=-1).astype(np.float32)
    kept = [index for index, name in enumerate(columns) if name != "heading"]
    parts = [np.sin(radians), np.cos(radians), d_lon, d_lat, d_heading]
    if encoding == ENCODING_RELATIVE_FOURIER:
        for wavelength in FOURIER_WAVELENGTHS_M:
            for axis in (x, y):
                phase = axis * (2.0 * np.pi / wavelength)
                parts += [np.sin(phase), np.cos(phase)]
    extra = np.stack(parts, axis=-1)
    return np.concatenate([features[:, :, kept], extra], axis=-1).astype(np.float32)
