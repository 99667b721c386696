"""state_cap: what the last frame tells within 3 s of the event, fitted on every window or on the near ones."""

from __future__ import annotations

import math

import numpy as np

from intent_core.experiments.roundabouts import state_cap
from intent_core.model.windows import WindowSet


def _windows(rng: np.random.Generator, count: int) -> WindowSet:
    """Windows of two columns: ``jEntryTurn`` tells the class only within 3 s of the event, and
    there it is the very value that the windows of the other class show farther out (vehicles
    passing the place where these leave); ``xCenter`` (absolute) would tell it everywhere."""
    label = rng.integers(0, 2, count)
    near = rng.random(count) < 0.2
    time_to_event_s = np.where(near, rng.uniform(2.0, 3.0, count), rng.uniform(3.5, 9.0, count))
    # Near: class 0 at 0, class 1 at 1. Far: class 1 at 0 (passing where class 0 leaves), class 0 at 1.
    turn = np.where(near, label, 1 - label) + rng.normal(0.0, 0.05, count)
    features = np.zeros((count, 4, 2), dtype=np.float32)
    features[:, -1, 0] = turn
    features[:, -1, 1] = label * 100.0  # a giveaway the cap must not read
    nothing = np.zeros(count, dtype=np.int64)
    return WindowSet(
        features=features, label=label, recording_id=nothing, track_id=np.arange(count), end_frame=nothing,
        time_to_event_s=time_to_event_s, padded_frames=nothing, columns=("jEntryTurn", "xCenter"),
    )  # fmt: skip


def test_the_near_windows_read_apart_only_when_the_trees_know_they_are_near() -> None:
    rng = np.random.default_rng(0)
    cap = state_cap(_windows(rng, 4000), _windows(rng, 1000))
    assert cap.n > 100
    assert cap.near_only > 0.97  # near windows alone: jEntryTurn is the class
    # On every window the far ones (four in five) teach the opposite rule, and xCenter is not read.
    assert cap.every_window < 0.1


def test_no_window_within_3_s_gives_nan() -> None:
    rng = np.random.default_rng(1)
    far = _windows(rng, 200)
    far = far.subset(far.time_to_event_s >= 3.0)
    cap = state_cap(far, far)
    assert math.isnan(cap.every_window) and math.isnan(cap.near_only) and cap.n == 0
