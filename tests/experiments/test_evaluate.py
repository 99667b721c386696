"""Evaluating a saved model in-process: its metrics by hand, the baselines as training wrote them,
--no-write, and the split the forms offer first."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from intent_core.cli import main
from intent_core.experiments.runs import DataSpec, default_split, evaluate_saved, windows_of
from intent_core.model.checkpoint import IntentModel
from intent_core.model.fitted_baselines import BASELINES_FILE


@pytest.fixture()
def tiny_model(tiny_model_dir: Path) -> Path:
    return tiny_model_dir


@pytest.mark.slow
def test_evaluate_scores_the_model_by_hand_and_refits_the_baselines_training_wrote(
    tiny_model: Path, small_dataset_dir: Path, tmp_path: Path
) -> None:
    model_dir = tmp_path / "model"
    shutil.copytree(tiny_model, model_dir)
    trained = json.loads((model_dir / "metrics.json").read_text())
    before = (model_dir / "metrics.json").read_bytes()
    spec = DataSpec(small_dataset_dir, workspace=tmp_path / "ws")

    metrics = evaluate_saved(model_dir, spec, [8], write=False)
    assert (model_dir / "metrics.json").read_bytes() == before, "write=False (--no-write) leaves metrics.json alone"
    model = IntentModel.load(model_dir)
    windows = windows_of(DataSpec(small_dataset_dir, workspace=tmp_path / "other").labelled([8]), model.window)
    predicted = model.predict_raw(windows.features).argmax(axis=1)
    assert metrics["test"]["accuracy"] == pytest.approx(float(np.mean(predicted == windows.label)), abs=1e-12)
    assert (metrics["test"]["n"], metrics["test"]["recordings"]) == (len(windows), [8])
    # The baselines training saved in the folder, scored on the new test windows.
    saved = metrics["baselines"]
    for name in ("majority", "kinematic", "trees"):
        assert saved[name]["accuracy"] == pytest.approx(trained["baselines"][name]["accuracy"], abs=1e-12), name
    # Without the file: the same training recordings, split and balance as training used give
    # the same baselines again, and the refit is kept in the folder for the next evaluation.
    (model_dir / BASELINES_FILE).unlink()
    refitted = evaluate_saved(model_dir, spec, [8], write=False)["baselines"]
    assert refitted == saved
    assert (model_dir / BASELINES_FILE).is_file()
    # A damaged file is said in one stage line and fitted again.
    (model_dir / BASELINES_FILE).write_bytes(b"\x00" * 64)
    stages: list[str] = []
    assert evaluate_saved(model_dir, spec, [8], write=False, on_stage=stages.append)["baselines"] == saved
    assert any(f"Baselines file {model_dir / BASELINES_FILE} cannot be read" in stage for stage in stages), stages

    written = evaluate_saved(model_dir, spec, [8])
    assert json.loads((model_dir / "metrics.json").read_text()) == json.loads(json.dumps(written))
    assert written["epochs_run"] == trained["epochs_run"], "the other keys of metrics.json are kept"


def test_evaluate_without_the_training_recordings_scores_the_saved_baselines_else_drops_them(
    tiny_model: Path, small_dataset_dir: Path, tmp_path: Path
) -> None:
    data = tmp_path / "only_08"
    data.mkdir()
    for path in small_dataset_dir.glob("08_*"):
        shutil.copy(path, data / path.name)
    shutil.copy(small_dataset_dir / "location_102.roadmap.json", data)
    model_dir = tmp_path / "model"
    shutil.copytree(tiny_model, model_dir)
    config = json.loads((model_dir / "config.json").read_text())
    config["data"]["data_dir"] = str(tmp_path / "moved_away")
    (model_dir / "config.json").write_text(json.dumps(config))
    spec = DataSpec(data, workspace=tmp_path / "ws")
    # The baselines saved at training need none of the training recordings.
    kept = evaluate_saved(model_dir, spec, [8], write=False)
    assert {"majority", "kinematic", "trees"} <= set(kept["baselines"])
    (model_dir / BASELINES_FILE).unlink()
    metrics = evaluate_saved(model_dir, spec, [8])
    assert metrics["test"]["n"] > 0 and metrics["test"]["recordings"] == [8]
    assert metrics["test"] == kept["test"]
    assert "baselines" not in metrics, "no stale baselines (fitted for another test) beside the new test metrics"
    assert "baselines" not in json.loads((model_dir / "metrics.json").read_text())


def test_the_offered_split_is_the_folders_splits_json_else_all_but_the_last(tmp_path: Path) -> None:
    assert default_split(tmp_path, [3, 1, 2]) == ([3, 1], [2])
    (tmp_path / "splits.json").write_text(json.dumps({"train": [1, 2, 9], "test": [3, 8]}))
    assert default_split(tmp_path, [1, 2, 3]) == ([1, 2], [3]), "ids the folder lacks are dropped"
    assert default_split(tmp_path, [1, 2]) == ([1], [2]), "no test id left: the plain rule"
    (tmp_path / "splits.json").write_text("{not json")
    assert default_split(tmp_path, [1, 2, 3]) == ([1, 2], [3])


def test_evaluate_never_writes_into_a_shipped_model(
    tiny_model: Path, small_dataset_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    shipped = tmp_path / "models"
    model_dir = shipped / "released"
    shutil.copytree(tiny_model, model_dir)
    monkeypatch.setattr("intent_core.workspace.SHIPPED_MODELS_DIR", shipped)
    released = (model_dir / "metrics.json").read_bytes()
    (model_dir / BASELINES_FILE).unlink()  # a refit is not kept in a shipped folder either

    code = main(
        ["evaluate", "--model", str(model_dir), "--data", str(small_dataset_dir), "--test", "7", "--workspace", str(tmp_path / "ws")]
    )
    assert code == 0
    assert (model_dir / "metrics.json").read_bytes() == released, "the released metrics stand"
    assert not (model_dir / BASELINES_FILE).exists()
    assert "is a shipped model (read-only)" in capsys.readouterr().out
