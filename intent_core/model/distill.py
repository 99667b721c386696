"""Training targets that carry what trees learnt across junctions (#28: the `--distill` setting).

At a junction it never saw, the network fell behind gradient-boosted trees fitted on its own
inputs (the transfer preset: 0.931 against 0.958 at the held-out T-junction 102, 0.814 against
0.834 at the skewed crossing 103). The trees carry over better; the network learnt rules that hold
at its training junctions only. So each training window's target mixes its true maneuver with the
probabilities of trees that did not see that window's location: fitted on the other training
locations and predicted on this one, as at a new junction. A window those trees find ambiguous
(a lane offset that means "straight" at one junction and "right" at another) then asks the network
for less certainty, and one they get wrong asks it to hedge.

Only the training targets change: the trained model is the same network, run without any trees.
Measured and off in every preset (the README's #28 section): at 0.3 it drew level with the trees
at 102 but lost at 104, and the shipped model trained with it did worse at the INTERACTION
junctions it never saw (0.822 against 0.860), where the trees themselves carry over worse.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Final

import numpy as np

from intent_core.model.features import MANEUVER_CLASSES
from intent_core.model.metrics import TreesBaseline

MIN_GROUPS: Final[int] = 2
"""Groups needed to cross-fit: with fewer, no trees can predict a group they did not see."""


def cross_fitted_probabilities(
    features: np.ndarray, labels: np.ndarray, columns: tuple[str, ...], groups: np.ndarray, seed: int
) -> np.ndarray:
    """Per window (N, classes): the probabilities of trees fitted on every other group's windows.

    ``features`` (N, W, F) are the network's inputs (before standardisation), ``labels`` (N,)
    class indices, ``groups`` (N,) the window's location (or recording). A group whose others
    hold a single maneuver gets that maneuver for sure (TreesBaseline's one-class case)."""
    probabilities = np.zeros((len(labels), len(MANEUVER_CLASSES)), dtype=np.float64)
    for group in np.unique(groups):
        held = groups == group
        trees = TreesBaseline.fit(features[~held], labels[~held], columns, seed=seed)
        probabilities[held] = trees.predict_proba(features[held], columns)
    return probabilities


def distilled_targets(
    features: np.ndarray,
    labels: np.ndarray,
    columns: tuple[str, ...],
    recordings: np.ndarray,
    location_of: Mapping[int, int],
    share: float,
    seed: int,
) -> np.ndarray | None:
    """Training targets (N, classes) float32: ``1 - share`` of the one-hot maneuver plus ``share``
    of :func:`cross_fitted_probabilities`, cross-fitted over the training locations (each window's
    from its recording (N,) through ``location_of``), or over the recordings when there is one
    location. None when ``share`` is 0 or there is nothing to cross-fit over (one recording): the
    plain labels then."""
    if share <= 0 or not len(labels):
        return None
    recording_ids, per_window = np.unique(recordings, return_inverse=True)
    locations = np.array([location_of[int(recording_id)] for recording_id in recording_ids], dtype=np.int64)[per_window]
    groups = locations if len(np.unique(locations)) >= MIN_GROUPS else recordings
    if len(np.unique(groups)) < MIN_GROUPS:
        return None
    one_hot = np.eye(len(MANEUVER_CLASSES))[labels]
    soft = cross_fitted_probabilities(features, labels, columns, groups, seed)
    return np.asarray((1.0 - share) * one_hot + share * soft, dtype=np.float32)
