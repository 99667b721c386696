"""The baselines fitted on a model's own training windows, kept in its folder as plain arrays.

``evaluate`` scores a saved model beside its baselines on new test recordings. Refitting them means
labelling and windowing every training recording again (most of a minute and most of the memory on
the sample); the fit happens once, when the model is trained, and is saved beside its weights in
``baselines.safetensors``: the majority class, the kinematic threshold and the gradient-boosted
trees as node arrays (never a pickle: loading runs no code). The trees predict here, vectorised
over windows and trees, with scikit-learn's own rule (``x <= threshold`` goes left, a missing value
goes where training sent it), so a loaded baseline gives what the fitted one gave.

A model trained with ``trees_weight`` keeps the trees on its inputs a second time, as its own
``trees.safetensors`` (:class:`FittedTrees`): part of what it predicts, not a baseline that an
evaluation may fit again.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from intent_core.errors import IntentError
from intent_core.model.features import MANEUVER_CLASSES
from intent_core.model.metrics import (
    KinematicBaseline,
    MajorityBaseline,
    TreesBaseline,
    classification_metrics,
    one_hot,
    window_summary,
)

if TYPE_CHECKING:
    from intent_core.model.settings import WindowConfig
    from intent_core.model.windows import WindowSet

BASELINES_FILE: Final[str] = "baselines.safetensors"
BASELINES_FORMAT: Final[str] = "intent-baselines/1"
TREES_FILE: Final[str] = "trees.safetensors"
"""A model's own trees (``trees_weight`` above 0): part of its predictions, unlike its baselines."""
TREES_FORMAT: Final[str] = "intent-trees/1"
TREES_ON_INPUTS: Final[str] = "trees_inputs"
"""The baseline name of the trees fitted on a junction-relative model's own inputs."""
NETWORKS_ALONE: Final[str] = "networks"
"""The baseline name of a model's networks without its trees (a model with ``trees_weight``)."""
MAX_TREE_NODES: Final[int] = 2_000_000
"""More nodes than any fit here makes (200 iterations x 3 classes x 61 nodes is 36,600): a file
claiming more is refused before it is read into memory."""
_PREDICT_CELLS: Final[int] = 100_000
"""Windows x trees walked at once: bounds the memory of a prediction (about 4 MB; at 500,000 the
walk's index arrays put `evaluate` of the sample's test recordings 20-25 MB higher)."""


class BaselinesFileError(IntentError, ValueError):
    """A baselines file that cannot be read or does not hold well-formed baselines."""


@dataclass(frozen=True)
class TreeArrays:
    """Every tree of a fitted HistGradientBoostingClassifier, its nodes concatenated.

    Shapes: nodes (M,) for ``feature``, ``threshold``, ``missing_left``, ``left``, ``right``,
    ``leaf`` and ``value`` (children as indices into the whole array); trees (T,) for ``root`` and
    ``output`` (the raw-score column each tree adds to); ``start`` (K,) the initial raw scores;
    ``classes`` the maneuver index of each probability column (K = 1 column for two classes)."""

    feature: np.ndarray
    threshold: np.ndarray
    missing_left: np.ndarray
    left: np.ndarray
    right: np.ndarray
    leaf: np.ndarray
    value: np.ndarray
    root: np.ndarray
    output: np.ndarray
    start: np.ndarray
    classes: tuple[int, ...]
    input_width: int

    @classmethod
    def of(cls, trees: TreesBaseline, input_width: int) -> TreeArrays | None:
        """The arrays of a fitted trees baseline (None for one fitted on one class)."""
        model = trees.model
        if model is None:
            return None
        nodes, roots, outputs, offset = [], [], [], 0
        for iteration in model._predictors:  # scikit-learn keeps the fitted trees here (pinned in requirements)
            for column, predictor in enumerate(iteration):
                tree = predictor.nodes
                nodes.append(tree)
                roots.append(offset)
                outputs.append(column)
                offset += len(tree)
        starts = np.cumsum([0] + [len(tree) for tree in nodes[:-1]])
        every = np.concatenate(nodes)
        shift = np.repeat(starts, [len(tree) for tree in nodes])
        leaf = every["is_leaf"].astype(bool)
        return cls(
            feature=np.where(leaf, 0, every["feature_idx"]).astype(np.int32),
            threshold=every["num_threshold"].astype(np.float64),
            missing_left=every["missing_go_to_left"].astype(bool),
            left=np.where(leaf, np.arange(len(every)), every["left"].astype(np.int64) + shift).astype(np.int32),
            right=np.where(leaf, np.arange(len(every)), every["right"].astype(np.int64) + shift).astype(np.int32),
            leaf=leaf,
            value=every["value"].astype(np.float64),
            root=np.asarray(roots, dtype=np.int32),
            output=np.asarray(outputs, dtype=np.int32),
            start=np.asarray(model._baseline_prediction, dtype=np.float64).reshape(-1),
            classes=trees.classes,
            input_width=input_width,
        )

    @cached_property
    def _walk_indices(self) -> tuple[np.ndarray, np.ndarray]:
        """Each node's children as ``[2 * node + goes left]`` and its feature, as intp (numpy
        converts any other index array on every gather): built once, not on every frame."""
        children = np.stack([self.right, self.left], axis=1).ravel().astype(np.intp)
        return children, self.feature.astype(np.intp)

    def raw_scores(self, summary: np.ndarray) -> np.ndarray:
        """(N, K) raw scores of window summaries (N, input_width): the start plus every tree's leaf.

        Every (window, tree) pair walks down at once; a pair leaves the walk at its leaf, so the
        work is the sum of the paths, not windows x trees x the deepest tree. The walking pairs are
        kept as compact arrays (their node, their row's start in the flat summaries) and a step is
        one gather per array, with intp indices: a frame of 144 real windows takes 9.2-9.4 ms against 12.8-13.2 ms for the
        walk indexed through a mask and two-dimensional gathers (the shipped model's 534 trees)."""
        summary = np.ascontiguousarray(summary, dtype=np.float64)
        trees, width = len(self.root), summary.shape[1]
        scores = np.tile(self.start, (len(summary), 1))
        children, feature = self._walk_indices
        rows_at_once = max(1, _PREDICT_CELLS // max(1, trees))
        for first in range(0, len(summary), rows_at_once):
            part = summary[first : first + rows_at_once]
            flat, missing = part.ravel(), bool(np.isnan(part).any())
            node = np.tile(self.root, len(part)).astype(np.intp)  # each pair's node, row-major
            pair = np.flatnonzero(~self.leaf[node])
            at, row_start = node[pair], (pair // trees) * width
            while pair.size:
                value = flat[row_start + feature[at]]
                go_left = value <= self.threshold[at]
                if missing:  # the rule for a missing value only where one is
                    go_left = np.where(np.isnan(value), self.missing_left[at], go_left)
                at = children[2 * at + go_left]
                walking = ~self.leaf[at]
                if not walking.all():
                    node[pair] = at
                    pair, at, row_start = pair[walking], at[walking], row_start[walking]
            leaf_values = self.value[node].reshape(len(part), trees)
            for column in range(len(self.start)):
                scores[first : first + len(part), column] += leaf_values[:, self.output == column].sum(axis=1)
        return scores

    def predict_proba(self, summary: np.ndarray) -> np.ndarray:
        """(N, len(MANEUVER_CLASSES)) probabilities, as the fitted classifier's predict_proba."""
        scores = self.raw_scores(summary)
        probabilities = np.zeros((len(summary), len(MANEUVER_CLASSES)))
        if scores.shape[1] == 1:  # two classes: one score, the logit of the second
            second = 1.0 / (1.0 + np.exp(-scores[:, 0]))
            probabilities[:, list(self.classes)] = np.column_stack([1.0 - second, second])
        else:
            shifted = np.exp(scores - scores.max(axis=1, keepdims=True))
            probabilities[:, list(self.classes)] = shifted / shifted.sum(axis=1, keepdims=True)
        return probabilities

    def tensors(self, prefix: str) -> dict[str, np.ndarray]:
        """The arrays under ``prefix.`` names (one safetensors file holds every baseline)."""
        return {f"{prefix}.{name}": np.ascontiguousarray(getattr(self, name)).astype(dtype) for name, dtype in _STORED.items()}

    @classmethod
    def from_tensors(
        cls,
        tensors: dict[str, np.ndarray],
        prefix: str,
        classes: tuple[int, ...],
        input_width: int,
        where: Path,
        what: str = "Baselines file",
    ) -> TreeArrays:
        """Arrays read back, checked so a walk always ends at a leaf inside the arrays (``what`` names the file in errors)."""

        def take(name: str) -> np.ndarray:
            array = tensors.get(f"{prefix}.{name}")
            if array is None or array.ndim != 1:
                raise BaselinesFileError(f"{what} {where}: {prefix}.{name} is missing or not a flat array.")
            return array.astype(_LOADED[name])

        arrays = {name: take(name) for name in _STORED}
        nodes = len(arrays["value"])
        if nodes > MAX_TREE_NODES or any(len(arrays[name]) != nodes for name in _NODE_ARRAYS):
            raise BaselinesFileError(f"{what} {where}: the node arrays of {prefix} differ in length or exceed {MAX_TREE_NODES:,} nodes.")
        index = np.arange(nodes)
        inner = ~arrays["leaf"]
        children_ahead = (arrays["left"][inner] > index[inner]).all() and (arrays["right"][inner] > index[inner]).all()
        in_range = (arrays["left"] < nodes).all() and (arrays["right"] < nodes).all() and (arrays["root"] < nodes).all()
        if not (children_ahead and in_range and (arrays["root"] >= 0).all()):
            raise BaselinesFileError(
                f"{what} {where}: the trees of {prefix} point outside themselves (expected children after their parent)."
            )
        if ((arrays["feature"][inner] < 0) | (arrays["feature"][inner] >= input_width)).any():
            raise BaselinesFileError(f"{what} {where}: a tree of {prefix} reads an input beyond the {input_width} it was fitted on.")
        width = len(arrays["start"])
        if width != (1 if len(classes) == 2 else len(classes)) or ((arrays["output"] < 0) | (arrays["output"] >= width)).any():
            raise BaselinesFileError(f"{what} {where}: the scores of {prefix} do not match its {len(classes)} classes.")
        # A leaf points at itself, whatever the file says, so a walk stops there.
        arrays["left"] = np.where(arrays["leaf"], index, arrays["left"]).astype(np.int32)
        arrays["right"] = np.where(arrays["leaf"], index, arrays["right"]).astype(np.int32)
        return cls(**arrays, classes=classes, input_width=input_width)


_STORED: Final[dict[str, Any]] = {
    "feature": np.int32,
    "threshold": np.float64,
    "missing_left": np.uint8,
    "left": np.int32,
    "right": np.int32,
    "leaf": np.uint8,
    "value": np.float64,
    "root": np.int32,
    "output": np.int32,
    "start": np.float64,
}
_LOADED: Final[dict[str, Any]] = {**_STORED, "missing_left": bool, "leaf": bool}
_NODE_ARRAYS: Final[tuple[str, ...]] = ("feature", "threshold", "missing_left", "left", "right", "leaf", "value")


@dataclass(frozen=True)
class FittedTrees:
    """Trees fitted on window summaries, either one-class (sure of ``only``) or as arrays: a
    baseline, or a model's own trees beside its networks."""

    arrays: TreeArrays | None
    only: int | None
    columns: tuple[str, ...]

    def predict_proba(self, features: np.ndarray) -> np.ndarray:
        """(N, len(MANEUVER_CLASSES)) probabilities of windows (N, W, len(columns))."""
        if self.arrays is None:
            probabilities = np.zeros((len(features), len(MANEUVER_CLASSES)))
            probabilities[:, self.only] = 1.0
            return probabilities
        if not len(features):
            return np.zeros((0, len(MANEUVER_CLASSES)))
        return self.arrays.predict_proba(window_summary(features, self.columns))

    @classmethod
    def fit(cls, windows: WindowSet, seed: int) -> FittedTrees:
        """Trees on the summaries of ``windows`` (their features as they are: encode them first to fit on a model's inputs)."""
        trees = TreesBaseline.fit(windows.features, windows.label, windows.columns, seed=seed)
        width = 3 * len(windows.columns)
        return cls(arrays=TreeArrays.of(trees, width), only=trees.classes[0] if trees.model is None else None, columns=windows.columns)

    def header(self) -> dict[str, Any]:
        """What a file says of these trees beside their arrays."""
        return {"columns": list(self.columns), "only": self.only, "classes": list(self.arrays.classes) if self.arrays else None}

    def tensors(self, name: str) -> dict[str, np.ndarray]:
        """The arrays under ``name.`` (none for one-class trees)."""
        return self.arrays.tensors(name) if self.arrays is not None else {}

    def save(self, path: Path) -> Path:
        """Write these trees alone as ``path`` (a model's ``trees.safetensors``)."""
        return _write_file(Path(path), self.tensors("trees"), "trees", {"format": TREES_FORMAT, **self.header()})

    @classmethod
    def load(cls, path: Path) -> FittedTrees:
        """Trees written by :meth:`save`; a damaged file is one BaselinesFileError sentence."""
        header, tensors = _read_file(Path(path), "trees", "Trees file")
        try:
            if not isinstance(header, dict) or header.get("format") != TREES_FORMAT:
                raise KeyError("format")
            return _trees_from(header, tensors, "trees", Path(path), "Trees file")
        except (KeyError, TypeError, ValueError) as error:
            raise BaselinesFileError(f"Trees file {path}: its header is not {TREES_FORMAT} ({error}).") from None


@dataclass(frozen=True)
class FittedBaselines:
    """The baselines of one training set: majority, kinematic, trees (on the usual inD columns) and,
    for junction-relative windows, trees on the model's own inputs."""

    majority: int
    threshold_deg: float
    trees: FittedTrees
    trees_on_inputs: FittedTrees | None

    @classmethod
    def fit(cls, train: WindowSet, window: WindowConfig | None = None, seed: int = 0) -> FittedBaselines:
        """Fit every baseline on the (balanced) training windows; ``window`` says whether the
        windows carry junction-relative inputs (then the usual columns are the others)."""
        from intent_core.model.junction import ALL_JUNCTION_COLUMNS

        on_inputs = None
        if window is not None and window.needs_roadmap:
            on_inputs = FittedTrees.fit(train.encoded(window), seed)
            train = _usual_columns(train, ALL_JUNCTION_COLUMNS)
        kinematic = KinematicBaseline.fit(train.features, train.label, train.columns)
        return cls(
            majority=MajorityBaseline.fit(train.label).majority,
            threshold_deg=kinematic.threshold_deg,
            trees=FittedTrees.fit(train, seed),
            trees_on_inputs=on_inputs,
        )

    def metrics(self, test: WindowSet, window: WindowConfig | None = None) -> dict[str, Any]:
        """The baselines block of metrics.json for the test windows (same keys as before the file)."""
        from intent_core.model.junction import ALL_JUNCTION_COLUMNS

        encoded = test.encoded(window) if self.trees_on_inputs is not None and window is not None else None
        if window is not None and window.needs_roadmap:
            test = _usual_columns(test, ALL_JUNCTION_COLUMNS)
        for trees, windows in ((self.trees, test), (self.trees_on_inputs, encoded)):
            if trees is not None and windows is not None and windows.columns != trees.columns:
                raise BaselinesFileError(
                    f"The saved baselines read columns {', '.join(trees.columns)}; the test windows have {', '.join(windows.columns)}."
                )
        kinematic = KinematicBaseline(self.threshold_deg)
        result: dict[str, Any] = {
            "trees": classification_metrics(test.label, self.trees.predict_proba(test.features), test.time_to_event_s),
            "majority": {
                **classification_metrics(test.label, one_hot(MajorityBaseline(self.majority).predict(len(test))), test.time_to_event_s),
                "class": MANEUVER_CLASSES[self.majority],
            },
            "kinematic": {
                **classification_metrics(test.label, one_hot(kinematic.predict(test.features, test.columns)), test.time_to_event_s),
                "threshold_deg": self.threshold_deg,
            },
        }
        if self.trees_on_inputs is not None and encoded is not None:
            result[TREES_ON_INPUTS] = classification_metrics(
                encoded.label, self.trees_on_inputs.predict_proba(encoded.features), encoded.time_to_event_s
            )
        return result

    def save(self, folder: Path) -> Path:
        """Write ``baselines.safetensors`` into a model folder."""
        tensors: dict[str, np.ndarray] = {}
        header: dict[str, Any] = {"format": BASELINES_FORMAT, "majority": self.majority, "threshold_deg": self.threshold_deg, "trees": {}}
        for name, trees in (("trees", self.trees), (TREES_ON_INPUTS, self.trees_on_inputs)):
            if trees is None:
                continue
            header["trees"][name] = trees.header()
            tensors.update(trees.tensors(name))
        return _write_file(Path(folder) / BASELINES_FILE, tensors, "baselines", header)

    @classmethod
    def load(cls, folder: Path) -> FittedBaselines | None:
        """The baselines saved in a model folder; None when it has none. A damaged file is one
        BaselinesFileError sentence."""
        path = Path(folder) / BASELINES_FILE
        if not path.is_file():
            return None
        header, tensors = _read_file(path, "baselines", "Baselines file")
        try:
            if not isinstance(header, dict) or header.get("format") != BASELINES_FORMAT:
                raise KeyError("format")
            majority, threshold = int(header["majority"]), float(header["threshold_deg"])
            if not 0 <= majority < len(MANEUVER_CLASSES) or not np.isfinite(threshold):
                raise ValueError("majority or threshold")
            parts = {name: _trees_from(header["trees"][name], tensors, name, path) for name in header["trees"]}
            if "trees" not in parts or set(parts) - {"trees", TREES_ON_INPUTS}:
                raise KeyError("trees")
        except (KeyError, TypeError, ValueError) as error:
            raise BaselinesFileError(f"Baselines file {path}: its header is not {BASELINES_FORMAT} ({error}).") from None
        return cls(majority=majority, threshold_deg=threshold, trees=parts["trees"], trees_on_inputs=parts.get(TREES_ON_INPUTS))


def _write_file(path: Path, tensors: dict[str, np.ndarray], key: str, header: dict[str, Any]) -> Path:
    from safetensors.numpy import save_file

    if not tensors:
        tensors = {"none": np.zeros(0, dtype=np.uint8)}  # safetensors writes no file without a tensor
    save_file(tensors, str(path), metadata={key: json.dumps(header)})
    return path


def _read_file(path: Path, key: str, what: str) -> tuple[Any, dict[str, np.ndarray]]:
    """The JSON header under ``key`` and every tensor of a safetensors file; one sentence if unreadable."""
    from safetensors import SafetensorError, safe_open

    try:
        with safe_open(str(path), framework="numpy") as handle:
            header = json.loads((handle.metadata() or {}).get(key, "null"))
            tensors = {name: handle.get_tensor(name) for name in handle.keys()}  # noqa: SIM118 (a safe_open handle is not a dict)
    except (SafetensorError, OSError, ValueError) as error:
        raise BaselinesFileError(f"{what} {path} cannot be read ({error}); expected a safetensors file written by train.") from None
    return header, tensors


def _trees_from(entry: dict[str, Any], tensors: dict[str, np.ndarray], name: str, where: Path, what: str = "Baselines file") -> FittedTrees:
    columns = tuple(str(column) for column in entry["columns"])
    if entry.get("only") is not None:
        only = int(entry["only"])
        if not 0 <= only < len(MANEUVER_CLASSES):
            raise ValueError(f"{name} is sure of class {only}")
        return FittedTrees(arrays=None, only=only, columns=columns)
    classes = tuple(int(c) for c in entry["classes"])
    if len(classes) < 2 or len(set(classes)) != len(classes) or not all(0 <= c < len(MANEUVER_CLASSES) for c in classes):
        raise ValueError(f"{name} classes {classes}")
    return FittedTrees(arrays=TreeArrays.from_tensors(tensors, name, classes, 3 * len(columns), where, what), only=None, columns=columns)


def _usual_columns(windows: WindowSet, junction_columns: tuple[str, ...] | frozenset[str]) -> WindowSet:
    usual = [index for index, name in enumerate(windows.columns) if name not in junction_columns]
    return replace(windows, features=windows.features[:, :, usual], columns=tuple(windows.columns[i] for i in usual))
