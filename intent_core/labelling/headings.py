"""Heading-range suggestions for a drawn road region (used by the road editor).

The headings of moving vehicles inside the polygon are split into modes at circular gaps wider
than ``min_gap_deg`` (a two-way road gives two modes about 180 degrees apart). For each mode the
suggestion is the shortest circular range that covers ``coverage`` of that mode's headings,
widened by ``margin_deg`` on both sides and never narrower than ``min_width_deg``: a vehicle turning
out of the region at its junction edge heads well off the road's axis, and a range that fits only
the straight rows (2-4 degrees on a straight road) leaves those rows on no road.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import pandas as pd
import shapely

from intent_core.constants import MOVING_MIN_SPEED_MPS
from intent_core.data.agents import agent_type_of_tracks, is_vulnerable
from intent_core.roadmap import HeadingRange

DEFAULT_COVERAGE: Final[float] = 0.99
DEFAULT_MARGIN_DEG: Final[float] = 10.0
"""Added on both sides of the covering range."""
DEFAULT_MIN_WIDTH_DEG: Final[float] = 40.0
"""No suggested range is narrower (the shipped sample roadmaps use 70 degrees)."""
MIN_GAP_DEG: Final[float] = 30.0
MIN_MODE_SHARE: Final[float] = 0.1
MAX_MODES: Final[int] = 2


@dataclass(frozen=True)
class HeadingSuggestion:
    """A proposed range: ``share`` of the polygon's moving headings are in its mode (``samples``
    rows), and the range covers ``covered`` of that mode's rows."""

    heading: HeadingRange
    share: float
    samples: int
    covered: float = 1.0

    def describe(self) -> str:
        """E.g. "285°–338° · covers 99.3% of 1,204 rows"."""
        return f"{self.heading.lo_deg:g}°–{self.heading.hi_deg:g}° · covers {self.covered:.1%} of {self.samples:,} rows"


def moving_vehicle_headings(
    polygon: Sequence[tuple[float, float]] | shapely.Polygon,
    tracks: pd.DataFrame,
    tracks_meta: pd.DataFrame | None = None,
    min_speed_mps: float = MOVING_MIN_SPEED_MPS,
) -> np.ndarray:
    """Headings (deg, shape (M,)) of the rows inside ``polygon`` of vehicles moving faster than ``min_speed_mps``."""
    shape = polygon if isinstance(polygon, shapely.Polygon) else shapely.Polygon(polygon)
    speed = np.hypot(tracks["xVelocity"].to_numpy(), tracks["yVelocity"].to_numpy())
    keep = speed > min_speed_mps
    if tracks_meta is not None:
        types = agent_type_of_tracks(tracks_meta)
        vru_ids = types.index.to_numpy()[is_vulnerable(types.to_numpy())]
        keep &= ~np.isin(tracks["trackId"].to_numpy(), vru_ids)
    x, y = tracks["xCenter"].to_numpy(), tracks["yCenter"].to_numpy()
    min_x, min_y, max_x, max_y = shape.bounds
    keep &= (x >= min_x) & (x <= max_x) & (y >= min_y) & (y <= max_y)
    rows = np.flatnonzero(keep)
    shapely.prepare(shape)
    inside = rows[shapely.contains_xy(shape, x[rows], y[rows])]
    return np.asarray(np.mod(tracks["heading"].to_numpy()[inside], 360.0))


def _shortest_cover(unwrapped_deg: np.ndarray, coverage: float) -> tuple[float, float]:
    """Shortest window of sorted, unwrapped headings holding ``coverage`` of them: (lo, hi), unwrapped."""
    count = len(unwrapped_deg)
    keep = max(1, min(count, math.ceil(coverage * count - 1e-9)))
    spans = unwrapped_deg[keep - 1 :] - unwrapped_deg[: count - keep + 1]
    start = int(np.argmin(spans))
    return float(unwrapped_deg[start]), float(unwrapped_deg[start + keep - 1])


def _widened(lo_unwrapped: float, hi_unwrapped: float, margin_deg: float, min_width_deg: float) -> tuple[float, float]:
    """(lo, hi) unwrapped, ``margin_deg`` wider on each side and at least ``min_width_deg`` wide."""
    lo, hi = lo_unwrapped - margin_deg, hi_unwrapped + margin_deg
    if hi - lo < min_width_deg:
        centre = (lo + hi) / 2
        lo, hi = centre - min_width_deg / 2, centre + min_width_deg / 2
    if hi - lo >= 360.0:
        return 0.0, 360.0
    return lo, hi


def suggest_heading_ranges(
    headings_deg: np.ndarray,
    coverage: float = DEFAULT_COVERAGE,
    min_gap_deg: float = MIN_GAP_DEG,
    min_mode_share: float = MIN_MODE_SHARE,
    margin_deg: float = DEFAULT_MARGIN_DEG,
    min_width_deg: float = DEFAULT_MIN_WIDTH_DEG,
) -> list[HeadingSuggestion]:
    """One suggestion per heading mode (at most two), largest mode first; [] without headings."""
    if not 0.0 < coverage <= 1.0:
        raise ValueError(f"coverage must be in (0, 1], got {coverage}")
    if not 0.0 <= margin_deg < 180.0:
        raise ValueError(f"margin_deg must be in [0, 180), got {margin_deg}")
    if not 0.0 <= min_width_deg <= 360.0:
        raise ValueError(f"min_width_deg must be in [0, 360], got {min_width_deg}")
    headings = np.sort(np.mod(np.asarray(headings_deg, dtype=float), 360.0))
    total = len(headings)
    if total == 0:
        return []
    gaps = np.diff(np.concatenate([headings, [headings[0] + 360.0]]))
    # Start the circle just after its widest gap, so no mode is split by the 0/360 seam.
    first = (int(np.argmax(gaps)) + 1) % total
    unwrapped = np.concatenate([headings[first:], headings[:first] + 360.0])
    cuts = np.flatnonzero(np.diff(unwrapped) > min_gap_deg) + 1
    modes = [mode for mode in np.split(unwrapped, cuts) if len(mode) / total >= min_mode_share]
    if not modes:
        modes = [unwrapped]
    modes = sorted(modes, key=len, reverse=True)[:MAX_MODES]
    suggestions = []
    for mode in modes:
        lo, hi = _widened(*_shortest_cover(mode, coverage), margin_deg, min_width_deg)
        # Whole degrees, rounded outwards; a range that then spans the circle is the full circle
        # (359.4 degrees rounded out would otherwise read 115-115, a range of nothing).
        lo, hi = math.floor(lo), math.ceil(hi)
        heading = HeadingRange(0.0, 360.0) if hi - lo >= 360 else HeadingRange(float(lo % 360), float(hi % 360))
        covered = float(np.mean(heading.contains(np.mod(mode, 360.0))))
        suggestions.append(HeadingSuggestion(heading, share=len(mode) / total, samples=len(mode), covered=covered))
    return suggestions


def suggest_for_polygon(
    polygon: Sequence[tuple[float, float]] | shapely.Polygon,
    tracks: pd.DataFrame,
    tracks_meta: pd.DataFrame | None = None,
    coverage: float = DEFAULT_COVERAGE,
    margin_deg: float = DEFAULT_MARGIN_DEG,
    min_width_deg: float = DEFAULT_MIN_WIDTH_DEG,
) -> list[HeadingSuggestion]:
    """The road editor's call: suggestions from the moving vehicles inside a drawn polygon."""
    headings = moving_vehicle_headings(polygon, tracks, tracks_meta)
    return suggest_heading_ranges(headings, coverage=coverage, margin_deg=margin_deg, min_width_deg=min_width_deg)
