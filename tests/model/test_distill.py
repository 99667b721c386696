"""Distilled training targets: trees cross-fitted over the training locations, mixed with the labels."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from intent_core.model.distill import cross_fitted_probabilities, distilled_targets
from intent_core.model.network import ModelConfig
from intent_core.model.settings import TrainConfig
from intent_core.model.training import train_model
from intent_core.model.windows import WindowSet

COLUMNS = ("offset", "noise")


def _two_junctions(count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Windows (N, 6, 2) of two locations whose cue means opposite things: at location 1 a positive
    offset is a left turn (1), at location 2 a right turn (2); a negative one is straight at both."""
    rng = np.random.default_rng(seed)
    locations = np.repeat([1, 2], count // 2)
    offset = rng.choice([-1.0, 1.0], size=count)
    labels = np.where(offset < 0, 0, np.where(locations == 1, 1, 2)).astype(np.int64)
    features = rng.normal(0, 0.05, (count, 6, 2))
    features[:, :, 0] += offset[:, None]
    return features.astype(np.float32), labels, locations


def test_each_location_gets_the_probabilities_of_trees_that_never_saw_it() -> None:
    features, labels, locations = _two_junctions(400)
    probabilities = cross_fitted_probabilities(features, labels, COLUMNS, locations, seed=0)
    assert probabilities.shape == (400, 3)
    np.testing.assert_allclose(probabilities.sum(axis=1), 1.0, atol=1e-9)
    turning = labels != 0
    # Trees fitted on location 2 alone call location 1's left turns right, and the other way round.
    assert (probabilities[turning & (locations == 1)].argmax(axis=1) == 2).all()
    assert (probabilities[turning & (locations == 2)].argmax(axis=1) == 1).all()
    # Straight means the same at both: the other location's trees get it right.
    assert (probabilities[~turning].argmax(axis=1) == 0).all()


def test_the_targets_mix_the_labels_with_the_cross_fitted_trees_by_the_share() -> None:
    features, labels, locations = _two_junctions(200)
    recordings = locations * 10  # recording 10 at location 1, recording 20 at location 2
    targets = distilled_targets(features, labels, COLUMNS, recordings, {10: 1, 20: 2}, share=0.3, seed=0)
    assert targets is not None and targets.dtype == np.float32 and targets.shape == (200, 3)
    soft = cross_fitted_probabilities(features, labels, COLUMNS, locations, seed=0)
    expected = 0.7 * np.eye(3)[labels] + 0.3 * soft
    np.testing.assert_allclose(targets, expected, atol=1e-6)
    assert (targets[np.arange(200), labels] >= 0.7 - 1e-6).all(), "the true maneuver keeps at least 1 - share"


def test_one_location_cross_fits_over_its_recordings_and_one_recording_gets_plain_labels() -> None:
    features, labels, locations = _two_junctions(200)
    recordings = locations * 10
    one_location = {10: 5, 20: 5}
    by_recording = distilled_targets(features, labels, COLUMNS, recordings, one_location, share=0.5, seed=0)
    by_location = distilled_targets(features, labels, COLUMNS, recordings, {10: 1, 20: 2}, share=0.5, seed=0)
    assert by_recording is not None
    np.testing.assert_allclose(by_recording, by_location, err_msg="the same two groups, as recordings or as locations")
    one_recording = np.full(200, 10)
    assert distilled_targets(features, labels, COLUMNS, one_recording, one_location, share=0.5, seed=0) is None
    assert distilled_targets(features, labels, COLUMNS, recordings, {10: 1, 20: 2}, share=0.0, seed=0) is None


def _windows(features: np.ndarray, labels: np.ndarray) -> WindowSet:
    zeros = np.zeros(len(labels), dtype=np.int64)
    return WindowSet(features, labels, zeros, np.arange(len(labels)), zeros, np.full(len(labels), 3.0), zeros, COLUMNS)


def test_training_follows_the_targets_instead_of_the_labels() -> None:
    features, labels, _ = _two_junctions(300)
    train = _windows(features, labels)
    config = ModelConfig(input_size=2, layers=1, units=8)
    # Targets that say "right" for every window, whatever its label.
    all_right = np.tile(np.array([0.0, 0.0, 1.0], dtype=np.float32), (300, 1))
    trained = train_model(train, train.subset(np.arange(0)), config, TrainConfig(epochs=6, seed=0), targets=all_right)
    plain = train_model(train, train.subset(np.arange(0)), config, TrainConfig(epochs=6, seed=0))
    with_targets = trained.model(torch.from_numpy(trained.standardiser.transform(features))).argmax(dim=1).numpy()
    with_labels = plain.model(torch.from_numpy(plain.standardiser.transform(features))).argmax(dim=1).numpy()
    assert (with_targets == 2).mean() > 0.95
    straight = labels == 0
    assert (with_labels[straight] == 0).mean() > 0.9, "with the labels, straight is learnt (the offset's sign)"


def test_targets_of_the_wrong_shape_are_one_sentence() -> None:
    features, labels, _ = _two_junctions(40)
    with pytest.raises(ValueError, match=r"targets have shape \(40, 2\); expected \(40, 3\)"):
        train_model(
            _windows(features, labels),
            _windows(features, labels),
            ModelConfig(input_size=2, layers=1, units=4),
            TrainConfig(epochs=1),
            targets=np.ones((40, 2)),
        )
