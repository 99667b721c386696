"""Classification metrics in the metrics.json contract, earliness bins, and the baselines."""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from threadpoolctl import threadpool_limits

from intent_core.model.features import MANEUVER_CLASSES
from intent_core.roadmap import wrap_deg_signed

EARLINESS_EDGES_S: Final[tuple[float, ...]] = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0)
"""Bin edges of time-to-event (seconds); the last bin is open (``to_s`` null)."""
NEAR_EVENT_S: Final[float] = 3.0
"""The "within 3 s of the event" columns (and the windows ``near_event_weight`` weights): windows
ending at most this long before it."""
_EPSILON: Final[float] = 1e-12
LATERAL_GAIN_DEG_PER_MPS: Final[float] = 10.0
"""Weight of the mean lateral velocity in the kinematic baseline's turn signal."""


def confusion_matrix(y_true: np.ndarray, y_pred: np.ndarray, classes: int = len(MANEUVER_CLASSES)) -> np.ndarray:
    """(classes, classes): rows are true classes, columns predicted."""
    matrix = np.zeros((classes, classes), dtype=np.int64)
    np.add.at(matrix, (y_true, y_pred), 1)
    return matrix


def _per_class(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    true_positive = np.diag(matrix).astype(float)
    predicted = matrix.sum(axis=0).astype(float)
    support = matrix.sum(axis=1).astype(float)
    precision = np.divide(true_positive, predicted, out=np.zeros_like(true_positive), where=predicted > 0)
    recall = np.divide(true_positive, support, out=np.zeros_like(true_positive), where=support > 0)
    f1 = np.divide(2 * precision * recall, precision + recall, out=np.zeros_like(true_positive), where=(precision + recall) > 0)
    return precision, recall, f1, support


def _summary(y_true: np.ndarray, y_pred: np.ndarray) -> tuple[float | None, float | None]:
    if len(y_true) == 0:
        return None, None
    matrix = confusion_matrix(y_true, y_pred)
    _, _, f1, support = _per_class(matrix)
    present = support > 0
    return float(np.mean(y_true == y_pred)), float(f1[present].mean()) if present.any() else None


def classification_metrics(y_true: np.ndarray, probabilities: np.ndarray, time_to_event_s: np.ndarray | None = None) -> dict[str, Any]:
    """The contract's metrics of predicted class probabilities (N, classes) against labels (N,).

    Macro averages run over the classes present in ``y_true``; loss is the mean cross-entropy.
    """
    y_true = np.asarray(y_true, dtype=np.int64)
    probabilities = np.asarray(probabilities, dtype=np.float64)
    y_pred = probabilities.argmax(axis=1) if len(probabilities) else np.zeros(0, dtype=np.int64)
    matrix = confusion_matrix(y_true, y_pred)
    precision, recall, f1, support = _per_class(matrix)
    present = support > 0
    loss = float(-np.mean(np.log(np.clip(probabilities[np.arange(len(y_true)), y_true], _EPSILON, 1.0)))) if len(y_true) else None
    result: dict[str, Any] = {
        "n": int(len(y_true)),
        "accuracy": float(np.mean(y_true == y_pred)) if len(y_true) else None,
        "macro_f1": float(f1[present].mean()) if present.any() else None,
        "precision": float(precision[present].mean()) if present.any() else None,
        "recall": float(recall[present].mean()) if present.any() else None,
        "loss": loss,
        "per_class": {
            name: {"precision": float(precision[i]), "recall": float(recall[i]), "f1": float(f1[i]), "support": int(support[i])}
            for i, name in enumerate(MANEUVER_CLASSES)
        },
        "confusion": matrix.tolist(),
        "classes": list(MANEUVER_CLASSES),
    }
    if time_to_event_s is not None:
        result["earliness"] = earliness(y_true, y_pred, np.asarray(time_to_event_s, dtype=float))
    return result


def earliness(y_true: np.ndarray, y_pred: np.ndarray, time_to_event_s: np.ndarray) -> list[dict[str, Any]]:
    """Accuracy and macro-F1 of the windows binned by the time from their last frame to the event."""
    bins = []
    edges: list[float | None] = [*EARLINESS_EDGES_S, None]
    for low, high in itertools.pairwise(edges):
        inside = (time_to_event_s >= low) & ((time_to_event_s < high) if high is not None else True)
        accuracy, macro_f1 = _summary(y_true[inside], y_pred[inside])
        bins.append(
            {
                "from_s": float(low),  # type: ignore[arg-type]
                "to_s": None if high is None else float(high),
                "n": int(inside.sum()),
                "accuracy": accuracy,
                "macro_f1": macro_f1,
            }
        )
    return bins


def one_hot(classes: np.ndarray, count: int = len(MANEUVER_CLASSES)) -> np.ndarray:
    """Predicted classes as probabilities (a baseline is sure of its answer)."""
    probabilities = np.zeros((len(classes), count))
    probabilities[np.arange(len(classes)), classes] = 1.0
    return probabilities


@dataclass(frozen=True)
class MajorityBaseline:
    """Always predicts the most frequent training class."""

    majority: int

    @classmethod
    def fit(cls, labels: np.ndarray) -> MajorityBaseline:
        """The most frequent training label."""
        return cls(majority=int(np.bincount(labels, minlength=len(MANEUVER_CLASSES)).argmax()))

    def predict(self, count: int) -> np.ndarray:
        """The majority class ``count`` times."""
        return np.full(count, self.majority, dtype=np.int64)


def turn_signal_deg(features: np.ndarray, columns: tuple[str, ...]) -> np.ndarray:
    """Heading change over each raw window (deg, left positive) plus a lateral-motion term.

    ``features`` (N, W, F) in dataset units. The lateral term is the window's mean lateral
    velocity (m/s, left positive) times LATERAL_GAIN_DEG_PER_MPS.
    """
    heading = features[:, :, columns.index("heading")]
    change = wrap_deg_signed(heading[:, -1] - heading[:, 0])
    if "latVelocity" in columns:
        lateral: np.ndarray = features[:, :, columns.index("latVelocity")].mean(axis=1)
    else:
        radians = np.radians(heading)
        vx, vy = features[:, :, columns.index("xVelocity")], features[:, :, columns.index("yVelocity")]
        lateral = (-vx * np.sin(radians) + vy * np.cos(radians)).mean(axis=1)
    return np.asarray(change, dtype=float) + LATERAL_GAIN_DEG_PER_MPS * lateral


_THRESHOLDS_DEG: Final[np.ndarray] = np.concatenate([np.arange(0.25, 5.0, 0.25), np.arange(5.0, 45.0, 1.0)])


@dataclass(frozen=True)
class KinematicBaseline:
    """Left if the turn signal exceeds a threshold, right below its negative, straight otherwise.

    The threshold is the one with the best training macro-F1.
    """

    threshold_deg: float

    @classmethod
    def fit(cls, features: np.ndarray, labels: np.ndarray, columns: tuple[str, ...]) -> KinematicBaseline:
        """The heading-change threshold that best separates the training windows."""
        signal = turn_signal_deg(features, columns)
        scores = []
        for threshold in _THRESHOLDS_DEG:
            predicted = cls._classify(signal, threshold)
            scores.append(_summary(labels, predicted)[1] or 0.0)
        return cls(threshold_deg=float(_THRESHOLDS_DEG[int(np.argmax(scores))]))

    @staticmethod
    def _classify(signal: np.ndarray, threshold: float) -> np.ndarray:
        straight, left, right = (MANEUVER_CLASSES.index(name) for name in ("straight", "left", "right"))
        return np.where(signal > threshold, left, np.where(signal < -threshold, right, straight)).astype(np.int64)

    def predict(self, features: np.ndarray, columns: tuple[str, ...]) -> np.ndarray:
        """Straight, left or right from each window's heading change."""
        return self._classify(turn_signal_deg(features, columns), self.threshold_deg)


TREES_MAX_ITER: Final[int] = 200
TREES_LEARNING_RATE: Final[float] = 0.1
TREES_THREADS: Final[int] = 1
"""OpenMP threads of the trees' fit and prediction. On 2 cores, 500 windows fitted in 2.0-2.7 s on
one thread against 5.9-7.3 s on two, idle, and 2.5-3.6 s against 15-35 s beside one busy process
(OpenMP threads wait by spinning and starve each other); 22,000 windows of 51 inputs in 3.9 against
4.2 s idle and 4.3 against 9.7 s beside a busy process. The machine is rarely idle."""


def window_summary(features: np.ndarray, columns: tuple[str, ...]) -> np.ndarray:
    """Three summary vectors of each raw window (N, W, F) -> (N, 3F): its last frame, last minus
    first (heading wrapped to (-180, 180]) and its mean."""
    last, change = features[:, -1], features[:, -1] - features[:, 0]
    if "heading" in columns:
        index = columns.index("heading")
        change[:, index] = wrap_deg_signed(change[:, index])
    return np.concatenate([last, change, features.mean(axis=1)], axis=1)


@dataclass(frozen=True)
class TreesBaseline:
    """Gradient-boosted trees (scikit-learn's HistGradientBoostingClassifier) on
    :func:`window_summary`: a strong, fast non-sequential baseline on the very same windows."""

    model: Any
    classes: tuple[int, ...]

    @classmethod
    def fit(cls, features: np.ndarray, labels: np.ndarray, columns: tuple[str, ...], seed: int = 0) -> TreesBaseline:
        """Gradient-boosted trees on per-window summaries of the training windows."""
        from sklearn.ensemble import HistGradientBoostingClassifier

        present = np.unique(labels)
        if len(present) == 1:
            # Nothing to learn (a small split can hold one maneuver), and scikit-learn's one-class
            # probabilities have two columns: the baseline is sure of the one class.
            return cls(model=None, classes=(int(present[0]),))
        model = HistGradientBoostingClassifier(max_iter=TREES_MAX_ITER, learning_rate=TREES_LEARNING_RATE, random_state=seed)
        with threadpool_limits(limits=TREES_THREADS, user_api="openmp"):
            model.fit(window_summary(features, columns), labels)
        return cls(model=model, classes=tuple(int(c) for c in model.classes_))

    def predict_proba(self, features: np.ndarray, columns: tuple[str, ...]) -> np.ndarray:
        """(N, len(MANEUVER_CLASSES)) probabilities; a class absent from training gets 0."""
        probabilities = np.zeros((len(features), len(MANEUVER_CLASSES)))
        if self.model is None:
            probabilities[:, self.classes[0]] = 1.0
        elif len(features):
            with threadpool_limits(limits=TREES_THREADS, user_api="openmp"):
                probabilities[:, list(self.classes)] = self.model.predict_proba(window_summary(features, columns))
        return probabilities


def baselines_of(metrics: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The baselines block of a metrics.json: ``{name: metrics}``. Files written before the
    trees baseline nested them under ``"test"``; both read the same."""
    block = metrics.get("baselines") or {}
    if set(block) == {"test"} and isinstance(block["test"], dict):
        return dict(block["test"])
    return dict(block)


def accuracy_within(earliness: list[dict[str, Any]], seconds: float) -> float | None:
    """The accuracy over the earliness bins that end at or before ``seconds`` (weighted by their
    windows), None when they hold no window."""
    bins = [b for b in earliness if b["n"] and b["to_s"] is not None and b["to_s"] <= seconds]
    count = sum(b["n"] for b in bins)
    return sum(b["accuracy"] * b["n"] for b in bins) / count if count else None
