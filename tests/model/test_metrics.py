"""Metrics in the metrics.json contract, earliness bins, and the two baselines."""

from __future__ import annotations

import numpy as np
import pytest

from intent_core.model.metrics import EARLINESS_EDGES_S, KinematicBaseline, MajorityBaseline, classification_metrics, one_hot


def test_metrics_match_hand_computed_values() -> None:
    y_true = np.array([0, 0, 0, 1, 1, 2])
    y_pred = np.array([0, 0, 1, 1, 2, 2])
    metrics = classification_metrics(y_true, one_hot(y_pred), time_to_event_s=np.array([2.1, 2.2, 3.5, 5.0, 7.0, 2.4]))
    assert metrics["accuracy"] == pytest.approx(4 / 6)
    assert metrics["confusion"] == [[2, 1, 0], [0, 1, 1], [0, 0, 1]]
    # precision: straight 2/2, left 1/2, right 1/2; recall: 2/3, 1/2, 1/1
    assert metrics["per_class"]["straight"] == {"precision": 1.0, "recall": pytest.approx(2 / 3), "f1": pytest.approx(0.8), "support": 3}
    assert metrics["precision"] == pytest.approx((1 + 0.5 + 0.5) / 3)
    assert metrics["recall"] == pytest.approx((2 / 3 + 0.5 + 1) / 3)
    assert metrics["macro_f1"] == pytest.approx((0.8 + 0.5 + 2 / 3) / 3)
    assert metrics["loss"] == pytest.approx(-np.log(1e-12) * 2 / 6)


def test_earliness_bins_follow_the_contract() -> None:
    y = np.array([0, 1, 2, 0, 1])
    bins = classification_metrics(y, one_hot(np.array([0, 1, 0, 0, 2])), np.array([2.0, 2.49, 2.5, 5.9, 10.0]))["earliness"]
    assert [b["from_s"] for b in bins] == list(EARLINESS_EDGES_S)
    assert [b["to_s"] for b in bins] == [*EARLINESS_EDGES_S[1:], None]
    by_start = {b["from_s"]: b for b in bins}
    assert by_start[2.0]["n"] == 2 and by_start[2.0]["accuracy"] == 1.0
    assert by_start[2.5]["n"] == 1 and by_start[2.5]["accuracy"] == 0.0
    assert by_start[4.0]["n"] == 1 and by_start[6.0]["n"] == 1 and by_start[6.0]["to_s"] is None
    assert by_start[0.0] == {"from_s": 0.0, "to_s": 0.5, "n": 0, "accuracy": None, "macro_f1": None}


def test_majority_baseline() -> None:
    baseline = MajorityBaseline.fit(np.array([1, 1, 2, 0, 1]))
    assert baseline.majority == 1 and baseline.predict(3).tolist() == [1, 1, 1]


def test_kinematic_baseline_reads_heading_change_and_lateral_motion() -> None:
    columns = ("xCenter", "yCenter", "heading", "xVelocity", "yVelocity")
    count = 90
    rng = np.random.default_rng(0)
    label = np.repeat([0, 1, 2], count // 3)
    change = np.array([0.0, 20.0, -20.0])[label] + rng.normal(0, 2, count)
    features = np.zeros((count, 20, 5), dtype=np.float32)
    start = 355.0  # crossing 0/360 must not look like a turn
    features[:, :, 2] = (start + np.linspace(0, 1, 20)[None, :] * change[:, None]) % 360
    baseline = KinematicBaseline.fit(features, label, columns)
    assert 2.0 < baseline.threshold_deg < 18.0
    assert (baseline.predict(features, columns) == label).mean() > 0.97


def test_kinematic_baseline_reads_lateral_motion_left_positive() -> None:
    """No heading change at all: only the sideways velocity tells the classes apart, left
    (positive) from right, from the velocity components and from latVelocity alike."""
    count = 90
    rng = np.random.default_rng(1)
    label = np.repeat([0, 1, 2], count // 3)  # straight, left, right
    sideways = np.array([0.0, 1.0, -1.0])[label] + rng.normal(0, 0.1, count)  # m/s, left positive
    heading = 90.0  # facing north (+y): left is -x
    by_components = np.zeros((count, 20, 5), dtype=np.float32)
    by_components[:, :, 2] = heading
    by_components[:, :, 3] = -sideways[:, None]  # xVelocity
    by_components[:, :, 4] = 8.0  # yVelocity: forward
    columns = ("xCenter", "yCenter", "heading", "xVelocity", "yVelocity")
    baseline = KinematicBaseline.fit(by_components, label, columns)
    assert (baseline.predict(by_components, columns) == label).mean() > 0.97
    with_lateral = np.concatenate([by_components, sideways[:, None, None].repeat(20, axis=1).astype(np.float32)], axis=2)
    lateral_columns = (*columns, "latVelocity")
    assert (KinematicBaseline.fit(with_lateral, label, lateral_columns).predict(with_lateral, lateral_columns) == label).mean() > 0.97


def test_window_summary_by_hand() -> None:
    from intent_core.model.metrics import window_summary

    columns = ("xCenter", "heading")
    window = np.array([[[0.0, 350.0], [1.0, 355.0], [5.0, 10.0]]])  # x 0 -> 5, heading through north by +20 degrees
    summary = window_summary(window, columns)
    np.testing.assert_allclose(summary, [[5.0, 10.0, 5.0, 20.0, 2.0, 715.0 / 3]])


def test_trees_baseline_learns_what_a_window_summary_shows() -> None:
    """The class is the sign of the heading change (with noise on another column): the trees
    must find it, and a class they never saw gets probability 0."""
    from intent_core.model.metrics import TreesBaseline

    rng = np.random.default_rng(0)
    count = 600
    turn = rng.choice([-30.0, 0.0, 30.0], size=count)
    heading = np.linspace(0, 1, 20)[None, :] * turn[:, None] + 90.0
    features = np.stack([rng.normal(size=(count, 20)), heading], axis=-1)
    labels = np.select([turn == 0, turn > 0], [0, 1], 2)
    trees = TreesBaseline.fit(features[:400], labels[:400], ("noise", "heading"))
    probabilities = trees.predict_proba(features[400:], ("noise", "heading"))
    assert probabilities.shape == (200, 3)
    assert np.mean(probabilities.argmax(axis=1) == labels[400:]) > 0.97
    two_classes = TreesBaseline.fit(features[labels < 2], labels[labels < 2], ("noise", "heading"))
    assert (two_classes.predict_proba(features[:5], ("noise", "heading"))[:, 2] == 0).all()
    # A split with one maneuver only (small data): sure of it, for every window.
    one_class = TreesBaseline.fit(features[labels == 1], labels[labels == 1], ("noise", "heading"))
    np.testing.assert_array_equal(one_class.predict_proba(features[:4], ("noise", "heading")), [[0.0, 1.0, 0.0]] * 4)


def test_baselines_block_reads_old_and_new_layouts() -> None:
    from intent_core.model.metrics import baselines_of

    block = {"majority": {"accuracy": 0.3}, "kinematic": {"accuracy": 0.4}, "trees": {"accuracy": 0.7}}
    assert baselines_of({"baselines": block}) == block
    assert baselines_of({"baselines": {"test": block}}) == block, "metrics.json written before the trees baseline"
    assert baselines_of({}) == {}


def test_a_class_never_predicted_has_precision_zero_and_no_windows_have_no_loss() -> None:
    y_true = np.array([0, 1, 2, 2])
    probabilities = one_hot(np.array([0, 0, 1, 1]))  # right (2) is never predicted
    metrics = classification_metrics(y_true, probabilities)
    precision = {name: values["precision"] for name, values in metrics["per_class"].items()}
    assert precision == {"straight": 0.5, "left": 0.0, "right": 0.0}
    empty = classification_metrics(np.zeros(0, dtype=np.int64), np.zeros((0, 3)))
    assert empty["n"] == 0 and empty["loss"] is None and empty["accuracy"] is None


def test_accuracy_within_weights_the_bins_that_end_in_time_by_their_windows() -> None:
    from intent_core.model.metrics import accuracy_within

    bins = [
        {"from_s": 2.0, "to_s": 2.5, "n": 30, "accuracy": 1.0},
        {"from_s": 2.5, "to_s": 3.0, "n": 10, "accuracy": 0.6},
        {"from_s": 3.0, "to_s": 4.0, "n": 50, "accuracy": 0.0},
        {"from_s": 6.0, "to_s": None, "n": 99, "accuracy": 0.0},
    ]
    assert accuracy_within(bins, 3.0) == pytest.approx((30 * 1.0 + 10 * 0.6) / 40)
    assert accuracy_within(bins, 2.0) is None
