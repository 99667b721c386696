"""What the 2 s horizon leaves to read at a roundabout (#28; ``benchmarks/bench_roundabouts``).

At an intersection a vehicle 2-3 s before its exit road is on its entry road, and how it
approaches (where across the lane, how fast) tells its turn. At a roundabout it is circulating by
then: 2-3 s before leaving at an exit it is where every vehicle bound for a later exit passes too,
and until it starts to leave its state is theirs. :func:`state_cap` measures that on the windows
themselves: trees on the window's last frame, fitted on every window (what any model trained on
such recordings sees) against fitted on the windows within :data:`NEAR_EVENT_S` only (an oracle
told that the vehicle is about to leave), both scored on held-out windows within
:data:`NEAR_EVENT_S`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from intent_core.model.metrics import NEAR_EVENT_S
from intent_core.model.windows import WindowSet

ABSOLUTE_COLUMNS: Final[frozenset[str]] = frozenset(
    {"xCenter", "yCenter", "heading", "xVelocity", "yVelocity", "xAcceleration", "yAcceleration"}
)
"""Columns that name one junction's place and orientation, left out of :func:`state_cap`'s inputs."""


@dataclass(frozen=True)
class StateCap:
    """Accuracy on held-out windows within NEAR_EVENT_S of their event (``n`` of them)."""

    every_window: float
    near_only: float
    n: int


def _last_frame(windows: WindowSet, columns: list[int]) -> np.ndarray:
    return np.asarray(windows.features[:, -1, columns], dtype=np.float64)


def state_cap(train: WindowSet, test: WindowSet, seed: int = 0) -> StateCap:
    """Trees on the last frame's junction-relative inputs (every column but ABSOLUTE_COLUMNS),
    fitted on every window of ``train`` and on its windows within NEAR_EVENT_S only; each scored
    on the windows of ``test`` within NEAR_EVENT_S. NaN where a set has no such windows."""
    from sklearn.ensemble import HistGradientBoostingClassifier

    columns = [index for index, name in enumerate(train.columns) if name not in ABSOLUTE_COLUMNS]
    near_train = train.time_to_event_s < NEAR_EVENT_S
    near_test = test.time_to_event_s < NEAR_EVENT_S
    if not near_train.any() or not near_test.any():
        return StateCap(float("nan"), float("nan"), int(near_test.sum()))
    x_train, x_test = _last_frame(train, columns), _last_frame(test, columns)[near_test]
    truth = test.label[near_test]
    scores = []
    for chosen in (np.ones(len(train), dtype=bool), near_train):
        trees = HistGradientBoostingClassifier(random_state=seed).fit(x_train[chosen], train.label[chosen])
        scores.append(float(np.mean(trees.predict(x_test) == truth)))
    return StateCap(every_window=scores[0], near_only=scores[1], n=int(near_test.sum()))
