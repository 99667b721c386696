"""Agreement between two raters of the same items: Cohen's kappa with its confidence interval,
percent agreement, the confusion matrix, and the difference of their event frames.

Pure functions over arrays; the review rounds (``intent_core.rounds``) feed them the decisions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import pandas as pd

KAPPA_CONFIDENCE: Final[float] = 0.95
_Z_95: Final[float] = 1.959963984540054  # the normal quantile of a two-sided 95% interval


@dataclass(frozen=True)
class Kappa:
    """Cohen's kappa of ``n`` paired ratings, with its 95% interval (NaN where it is undefined:
    no items, or both raters used one and the same class only, so chance agreement is 1)."""

    n: int
    observed: float
    """The share of items the two rated alike (percent agreement / 100)."""
    expected: float
    """The agreement expected by chance from each rater's own class shares."""
    kappa: float
    low: float
    high: float


def cohen_kappa(first: np.ndarray, second: np.ndarray) -> Kappa:
    """Cohen's kappa of two raters' labels ``first`` and ``second`` (shape (n,), any hashable
    values). The interval is the large-sample one of Cohen (1960), SE = sqrt(po (1 - po) /
    (n (1 - pe)^2)), clipped to [-1, 1]."""
    first, second = np.asarray(first, dtype=object), np.asarray(second, dtype=object)
    if first.shape != second.shape or first.ndim != 1:
        raise ValueError(f"two raters need one label each per item, got shapes {first.shape} and {second.shape}")
    n = len(first)
    if n == 0:
        return Kappa(0, float("nan"), float("nan"), float("nan"), float("nan"), float("nan"))
    classes = sorted(set(first.tolist()) | set(second.tolist()), key=str)
    index = {value: i for i, value in enumerate(classes)}
    a = np.array([index[v] for v in first.tolist()])
    b = np.array([index[v] for v in second.tolist()])
    observed = float(np.mean(a == b))
    share_a = np.bincount(a, minlength=len(classes)) / n
    share_b = np.bincount(b, minlength=len(classes)) / n
    expected = float(np.dot(share_a, share_b))
    if expected >= 1.0:
        return Kappa(n, observed, expected, float("nan"), float("nan"), float("nan"))
    kappa = (observed - expected) / (1.0 - expected)
    half = _Z_95 * np.sqrt(observed * (1.0 - observed) / (n * (1.0 - expected) ** 2))
    return Kappa(n, observed, expected, float(kappa), float(max(-1.0, kappa - half)), float(min(1.0, kappa + half)))


def confusion_table(first: np.ndarray, second: np.ndarray, classes: list[str], names: tuple[str, str]) -> pd.DataFrame:
    """Counts of (first's label, second's label): rows ``names[0]``'s classes, columns ``names[1]``'s,
    in the order of ``classes`` (those that occur and are not listed come after them)."""
    present = [str(v) for v in np.concatenate([np.asarray(first, dtype=object), np.asarray(second, dtype=object)]).tolist()]
    order = [*classes, *sorted(set(present) - set(classes))]
    table = pd.crosstab(
        pd.Categorical([str(v) for v in first], categories=order),
        pd.Categorical([str(v) for v in second], categories=order),
        dropna=False,
    )
    table.index.name, table.columns.name = names
    return table.astype(int)


def event_difference_s(first_frames: np.ndarray, second_frames: np.ndarray, frame_rate_hz: np.ndarray) -> dict[str, float | int]:
    """How far apart two raters put the event: |first - second| / rate in seconds over the items
    both gave an event frame (NaN where one did not). Returns n, median and 90th percentile."""
    first = np.asarray(first_frames, dtype=float)
    second = np.asarray(second_frames, dtype=float)
    both = ~(np.isnan(first) | np.isnan(second))
    seconds = np.abs(first[both] - second[both]) / np.asarray(frame_rate_hz, dtype=float)[both] if both.any() else np.array([])
    if len(seconds) == 0:
        return {"n": 0, "median_s": float("nan"), "p90_s": float("nan")}
    return {"n": int(len(seconds)), "median_s": float(np.median(seconds)), "p90_s": float(np.percentile(seconds, 90))}
