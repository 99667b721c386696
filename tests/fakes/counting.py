"""A predictor that records which frames each batch asks the model for (tests of caching)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def count_batches(predictor, while_computing: Callable[[], object] | None = None) -> list[list[int]]:
    """Wrap ``predictor.frames_probabilities`` in place; returns the list each batch's frames are
    appended to. ``while_computing`` runs inside each batch, before the model (to hold it there)."""
    asked: list[list[int]] = []
    original = predictor.frames_probabilities

    def counted(frames: np.ndarray):
        asked.append([int(f) for f in frames])
        if while_computing is not None:
            while_computing()
        return original(frames)

    predictor.frames_probabilities = counted
    return asked
