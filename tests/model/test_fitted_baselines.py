"""The baselines kept in a model folder: the trees predict as scikit-learn's, a file round-trips,
and a damaged file is one sentence."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import load_file, save_file

from intent_core.model.fitted_baselines import BASELINES_FILE, BaselinesFileError, FittedBaselines, FittedTrees, TreeArrays
from intent_core.model.metrics import KinematicBaseline, MajorityBaseline, TreesBaseline, classification_metrics, window_summary
from intent_core.model.windows import WindowSet

COLUMNS = ("xCenter", "yCenter", "heading", "xVelocity", "yVelocity")


def _windows(count: int, classes: tuple[int, ...], seed: int) -> WindowSet:
    rng = np.random.default_rng(seed)
    label = rng.choice(np.asarray(classes), size=count)
    features = rng.normal(size=(count, 6, len(COLUMNS))).astype(np.float32)
    features[:, :, 2] = (features[:, :, 2] * 40 + label[:, None] * 30) % 360  # the heading tells the class, noisily
    features[rng.random(features.shape) < 0.02] = np.nan  # missing values take the side training gave them
    return WindowSet(
        features=features,
        label=label.astype(np.int64),
        recording_id=np.ones(count, dtype=np.int64),
        track_id=np.arange(count),
        end_frame=np.arange(count),
        time_to_event_s=rng.uniform(0, 5, count),
        padded_frames=np.zeros(count, dtype=np.int64),
        columns=COLUMNS,
    )


@pytest.mark.parametrize("classes", [(0, 1, 2), (0, 2)])
def test_the_trees_as_arrays_predict_what_scikit_learn_predicts(classes: tuple[int, ...]) -> None:
    train, test = _windows(600, classes, 1), _windows(300, (0, 1, 2), 2)
    fitted = TreesBaseline.fit(train.features, train.label, COLUMNS, seed=3)
    arrays = TreeArrays.of(fitted, 3 * len(COLUMNS))
    assert arrays is not None and len(arrays.root) > 10
    expected = fitted.predict_proba(test.features, COLUMNS)
    np.testing.assert_allclose(arrays.predict_proba(window_summary(test.features, COLUMNS)), expected, rtol=0, atol=1e-12)
    assert not np.allclose(expected, expected.mean(axis=0)), "the trees learnt something to compare"


def test_saved_baselines_score_as_the_fitted_ones_without_the_training_windows(tmp_path: Path) -> None:
    train, test = _windows(500, (0, 1, 2), 4), _windows(200, (0, 1, 2), 5)
    FittedBaselines.fit(train, seed=7).save(tmp_path)
    loaded = FittedBaselines.load(tmp_path)
    assert loaded is not None
    metrics = loaded.metrics(test)
    # Scored apart, with scikit-learn's own fit and the baselines' own classes.
    trees = TreesBaseline.fit(train.features, train.label, COLUMNS, seed=7)
    assert metrics["trees"] == classification_metrics(test.label, trees.predict_proba(test.features, COLUMNS), test.time_to_event_s)
    assert metrics["majority"]["class"] == ("straight", "left", "right")[MajorityBaseline.fit(train.label).majority]
    assert metrics["kinematic"]["threshold_deg"] == KinematicBaseline.fit(train.features, train.label, COLUMNS).threshold_deg
    assert "trees_inputs" not in metrics


def test_a_one_class_training_set_keeps_a_sure_baseline(tmp_path: Path) -> None:
    train, test = _windows(50, (2,), 6), _windows(20, (0, 1, 2), 7)
    FittedBaselines.fit(train).save(tmp_path)
    loaded = FittedBaselines.load(tmp_path)
    assert loaded is not None
    assert loaded.metrics(test)["trees"]["accuracy"] == pytest.approx(np.mean(test.label == 2))


def test_no_file_is_none_and_a_damaged_one_is_one_sentence(tmp_path: Path) -> None:
    assert FittedBaselines.load(tmp_path) is None
    FittedBaselines.fit(_windows(300, (0, 1, 2), 8)).save(tmp_path)
    path = tmp_path / BASELINES_FILE
    tensors = load_file(str(path))
    with open(path, "rb") as handle:
        header_length = int.from_bytes(handle.read(8), "little")
        metadata = json.loads(handle.read(header_length))["__metadata__"]
    inner = np.flatnonzero(tensors["trees.leaf"] == 0)[1]
    looping = dict(tensors)
    looping["trees.left"] = tensors["trees.left"].copy()
    looping["trees.left"][inner] = inner  # a node that is its own child would walk forever
    save_file(looping, str(path), metadata=metadata)
    with pytest.raises(BaselinesFileError, match=r"point outside themselves \(expected children after their parent\)"):
        FittedBaselines.load(tmp_path)
    wide = dict(tensors)
    wide["trees.feature"] = np.where(tensors["trees.leaf"] == 0, 99, 0).astype(np.int32)
    save_file(wide, str(path), metadata=metadata)
    with pytest.raises(BaselinesFileError, match="reads an input beyond the 15 it was fitted on"):
        FittedBaselines.load(tmp_path)
    save_file(tensors, str(path), metadata={"baselines": json.dumps({"format": "other"})})
    with pytest.raises(BaselinesFileError, match="its header is not intent-baselines/1"):
        FittedBaselines.load(tmp_path)
    path.write_bytes(b"not a safetensors file")
    with pytest.raises(BaselinesFileError, match="cannot be read"):
        FittedBaselines.load(tmp_path)


def test_trees_saved_alone_predict_as_fitted_and_a_damaged_file_names_itself(tmp_path: Path) -> None:
    """A model's own trees (``trees.safetensors``): what scikit-learn's fit predicts, after a round
    trip; a file of another format or with a tree reading beyond its inputs is one "Trees file" sentence."""
    train, test = _windows(400, (0, 1, 2), 9), _windows(100, (0, 1, 2), 10)
    path = FittedTrees.fit(train, seed=2).save(tmp_path / "trees.safetensors")
    expected = TreesBaseline.fit(train.features, train.label, COLUMNS, seed=2).predict_proba(test.features, COLUMNS)
    loaded = FittedTrees.load(path)
    assert loaded.columns == COLUMNS
    np.testing.assert_allclose(loaded.predict_proba(test.features), expected, rtol=0, atol=1e-12)
    tensors = load_file(str(path))
    save_file(tensors, str(path), metadata={"trees": json.dumps({"format": "intent-baselines/1"})})
    with pytest.raises(BaselinesFileError, match=r"^Trees file .* its header is not intent-trees/1"):
        FittedTrees.load(path)
    FittedTrees.fit(train, seed=2).save(path)
    with open(path, "rb") as handle:
        metadata = json.loads(handle.read(int.from_bytes(handle.read(8), "little")))["__metadata__"]
    wide = dict(tensors)
    wide["trees.feature"] = np.where(tensors["trees.leaf"] == 0, 99, 0).astype(np.int32)
    save_file(wide, str(path), metadata=metadata)
    with pytest.raises(BaselinesFileError, match=r"^Trees file .*: a tree of trees reads an input beyond the 15 it was fitted on"):
        FittedTrees.load(path)
