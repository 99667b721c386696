"""The shipped model is a trained model: on the bundled test recordings it scores what its
metrics.json says, and beats the kinematic baseline near the event (random weights would not)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from intent_core.experiments.runs import DataSpec, windows_of
from intent_core.model.checkpoint import IntentModel
from intent_core.model.metrics import KinematicBaseline
from intent_core.workspace import SAMPLE_DATA_DIR, SHIPPED_MODELS_DIR

NEAR_EVENT_S = 3.0
TOLERANCE = 0.01


def _recorded_accuracy_within(earliness: list[dict], seconds: float) -> float:
    """The accuracy over metrics.json's earliness buckets that end at or before ``seconds``."""
    buckets = [b for b in earliness if b["to_s"] is not None and b["to_s"] <= seconds and b["n"]]
    return sum(b["accuracy"] * b["n"] for b in buckets) / sum(b["n"] for b in buckets)


@pytest.mark.slow
def test_the_shipped_model_scores_its_recorded_accuracy_and_beats_the_kinematic_baseline_near_the_event(tmp_path) -> None:
    model_dir = SHIPPED_MODELS_DIR / "intent-base"
    model = IntentModel.load(model_dir)
    data = model.info["data"]
    spec = DataSpec(SAMPLE_DATA_DIR, workspace=tmp_path)
    junction = model.window.needs_roadmap
    test = windows_of(spec.labelled(data["test_recordings"], junction=junction), model.window)
    assert len(test) == data["windows"]["test"], "the same test windows as when the model was saved"

    near = test.time_to_event_s < NEAR_EVENT_S
    assert near.sum() > 150
    predicted = model.predict_raw(test.features[near]).argmax(axis=1)
    accuracy = float(np.mean(predicted == test.label[near]))
    recorded = _recorded_accuracy_within(json.loads((model_dir / "metrics.json").read_text())["test"]["earliness"], NEAR_EVENT_S)
    assert accuracy >= recorded - TOLERANCE

    # The sample's own training recordings (the model also trained on generated layouts not shipped).
    sample_train = json.loads((SAMPLE_DATA_DIR / "splits.json").read_text())["train"]
    train = windows_of(spec.labelled(sample_train, junction=junction), model.window)
    kinematic = KinematicBaseline.fit(train.features, train.label, train.columns).predict(test.features, test.columns)
    kinematic_accuracy = float(np.mean(kinematic[near] == test.label[near]))
    assert accuracy > kinematic_accuracy + 0.1, (accuracy, kinematic_accuracy)


def test_the_shipped_models_epochs_come_from_its_metrics_or_else_its_history(tmp_path) -> None:
    """The Models page shows the epochs metrics.json records, and for a model assembled from
    members (no ``epochs_run``) those its history.json holds, not None (#29)."""
    import shutil

    from intent_core.model.checkpoint import epochs_trained, read_metrics

    folder = SHIPPED_MODELS_DIR / "intent-base"
    history = json.loads((folder / "history.json").read_text())
    assert epochs_trained(folder) == read_metrics(folder)["epochs_run"] == len(history) > 0
    assembled = tmp_path / "assembled"
    shutil.copytree(folder, assembled)
    metrics = json.loads((assembled / "metrics.json").read_text())
    del metrics["epochs_run"]
    (assembled / "metrics.json").write_text(json.dumps(metrics))
    assert epochs_trained(assembled) == len(history)
    assert epochs_trained(assembled, {"epochs_run": 7}) == 7


@pytest.mark.slow
def test_the_shipped_model_reads_measured_tracks_as_well_as_exact_ones(tmp_path) -> None:
    """A real recording is measured: its heading and velocity never agree exactly, so a moving
    car's latVelocity is tenths of a m/s where a generated one's is 0. The sample's test
    recordings with a tracker's errors (every track at level 1): within 3 s of the event the
    shipped model stays at the bar of #28 (a model trained on exact recordings alone fell to
    0.44 there, below the majority class)."""
    from intent_core.model.junction import with_junction_columns
    from intent_core.model.noise import with_measurement_noise

    model = IntentModel.load(SHIPPED_MODELS_DIR / "intent-base")
    spec = DataSpec(SAMPLE_DATA_DIR, workspace=tmp_path)
    labelled = [
        (with_junction_columns(with_measurement_noise(recording, 1.0, seed=5, spread=False), spec.junction_roadmap_for(recording)), labels)
        for recording, labels in spec.labelled(model.info["data"]["test_recordings"])
    ]
    test = windows_of(labelled, model.window)
    near = test.time_to_event_s < NEAR_EVENT_S
    predicted = model.predict_raw(test.features).argmax(axis=1)
    assert float(np.mean(predicted[near] == test.label[near])) >= 0.85
    assert float(np.mean(predicted == test.label)) >= 0.70
