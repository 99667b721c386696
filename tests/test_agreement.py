"""Agreement math against scikit-learn's cohen_kappa_score, including the degenerate cases."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from sklearn.metrics import cohen_kappa_score, confusion_matrix

from intent_core.agreement import cohen_kappa, confusion_table, event_difference_s

CLASSES = ["straight", "left", "right", "u_turn", "unknown", "excluded"]


@pytest.mark.parametrize("seed", range(12))
def test_kappa_matches_scikit_learn_on_random_decision_sets(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 60))
    used = CLASSES[: int(rng.integers(2, len(CLASSES) + 1))]
    first = rng.choice(used, size=n)
    # The second rater agrees with the first about as often as real annotators would, at random.
    second = np.where(rng.random(n) < rng.random(), first, rng.choice(used, size=n))
    ours = cohen_kappa(first, second)
    theirs = cohen_kappa_score(first, second)
    if np.isnan(theirs):
        assert np.isnan(ours.kappa)
    else:
        assert ours.kappa == pytest.approx(theirs, abs=1e-12)
    assert ours.observed == pytest.approx(np.mean(first == second))
    assert ours.low <= ours.kappa <= ours.high or np.isnan(ours.kappa)


def test_kappa_of_total_disagreement_matches_scikit_learn() -> None:
    first = np.array(["left", "right"] * 5)
    second = np.array(["right", "left"] * 5)
    ours = cohen_kappa(first, second)
    assert ours.kappa == pytest.approx(cohen_kappa_score(first, second)) and ours.kappa == pytest.approx(-1.0)
    assert ours.observed == 0.0 and ours.low == -1.0


def test_kappa_of_one_class_only_is_undefined_as_in_scikit_learn() -> None:
    first = second = np.array(["straight"] * 7)
    with warnings.catch_warnings():  # scikit-learn warns of the single label and divides 0 by 0
        warnings.simplefilter("ignore")
        theirs = cohen_kappa_score(first, second)
    ours = cohen_kappa(first, second)
    assert np.isnan(theirs) and np.isnan(ours.kappa) and ours.observed == 1.0 and ours.expected == 1.0


def test_kappa_when_one_rater_uses_one_class_is_zero_as_in_scikit_learn() -> None:
    first = np.array(["straight"] * 6)
    second = np.array(["straight", "left", "straight", "right", "straight", "straight"])
    assert cohen_kappa(first, second).kappa == pytest.approx(cohen_kappa_score(first, second)) == pytest.approx(0.0)


def test_kappa_interval_narrows_with_more_items_and_holds_perfect_agreement() -> None:
    rng = np.random.default_rng(3)
    small = rng.choice(["left", "right", "straight"], size=20)
    noisy_small = np.where(rng.random(20) < 0.5, small, "left")
    large, noisy_large = np.tile(small, 10), np.tile(noisy_small, 10)
    a, b = cohen_kappa(small, noisy_small), cohen_kappa(large, noisy_large)
    assert a.kappa == pytest.approx(b.kappa) and a.low > -1.0 and a.high < 1.0  # not clipped
    # Cohen's large-sample interval, computed here from its parts: 1.96 sqrt(po (1 - po) / n) / (1 - pe).
    assert a.high - a.kappa == pytest.approx(1.959964 * np.sqrt(a.observed * (1 - a.observed) / 20) / (1 - a.expected), rel=1e-6)
    assert (b.high - b.low) == pytest.approx((a.high - a.low) / np.sqrt(10)), "ten times the tracks: sqrt(10) times narrower"
    assert (b.high - b.low) == pytest.approx((a.high - a.low) / np.sqrt(10), rel=1e-9)
    perfect = cohen_kappa(small, small)
    assert perfect.kappa == 1.0 and perfect.low == perfect.high == 1.0
    assert np.isnan(cohen_kappa(np.array([]), np.array([])).kappa)


def test_confusion_table_matches_scikit_learn_in_the_given_order() -> None:
    first = np.array(["left", "left", "right", "excluded", "straight"])
    second = np.array(["left", "right", "right", "straight", "straight"])
    table = confusion_table(first, second, CLASSES, ("ana", "bo"))
    assert list(table.index) == CLASSES and table.index.name == "ana" and table.columns.name == "bo"
    np.testing.assert_array_equal(table.to_numpy(), confusion_matrix(first, second, labels=CLASSES))


def test_event_difference_in_seconds_over_the_tracks_both_timed() -> None:
    first = np.array([100, 110, np.nan, 200, 150])
    second = np.array([100, 135, 50, np.nan, 100])
    rates = np.array([25.0, 25.0, 25.0, 25.0, 10.0])
    result = event_difference_s(first, second, rates)
    seconds = np.array([0.0, 1.0, 5.0])  # |0|/25, |25|/25, |50|/10
    assert result == {"n": 3, "median_s": pytest.approx(1.0), "p90_s": pytest.approx(np.percentile(seconds, 90))}
    assert event_difference_s(np.array([np.nan]), np.array([3.0]), np.array([25.0]))["n"] == 0
