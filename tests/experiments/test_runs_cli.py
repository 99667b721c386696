"""train / evaluate / ablate from the command line, end to end on small generated recordings."""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from intent_core.cli import main
from intent_core.workspace import REPO_ROOT


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    """``python -m intent_core ARGS``, run in this process: the same entry point, exit status and
    output, without a new interpreter importing torch for each of this file's commands.
    tests/labelling/test_pipeline.py and tests/data/test_ind.py run the real process."""
    if args[0] == "ablate":  # a sweep spawns worker processes: from a process of its own, as users run it
        return subprocess.run([sys.executable, "-m", "intent_core", *args], cwd=REPO_ROOT, capture_output=True, text=True, timeout=600)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exit_:  # argparse refusing a flag
            code = exit_.code if isinstance(exit_.code, int) else 1
    return subprocess.CompletedProcess(["python", "-m", "intent_core", *args], code, out.getvalue(), err.getvalue())


@pytest.fixture(scope="module")
def trained_model(small_dataset_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess[str]]:
    out = tmp_path_factory.mktemp("models") / "tiny"
    result = _cli(
        "train",
        "--data",
        str(small_dataset_dir),
        "--train",
        "7",
        "--test",
        "8",
        "--out",
        str(out),
        "--epochs",
        "2",
        "--layers",
        "1",
        "--units",
        "8",
        "--features",
        "7",
    )
    return out, result


@pytest.mark.slow
def test_train_writes_a_complete_model_folder(trained_model) -> None:
    out, result = trained_model
    assert result.returncode == 0, result.stderr
    assert "epoch   2/2" in result.stderr and "Traceback" not in result.stderr
    assert re.search(r"epoch   1/2 .* s, ETA 0m\d\ds\n", result.stderr), "the first epoch line gives the time left"
    assert "baseline majority" in result.stdout and "baseline kinematic" in result.stdout and "baseline trees" in result.stdout
    assert {p.name for p in out.iterdir()} >= {"weights.safetensors", "config.json", "metrics.json", "history.json", "curves.png"}
    config = json.loads((out / "config.json").read_text())
    assert config["window"] == {
        "feature_set": "7", "window_frames": 20, "stride_frames": 12, "horizon_s": 2.0, "encoding": "raw",
        "frame_rate_hz": 25.0, "window_s": 0.8, "stride_s": 0.48,
    }  # fmt: skip
    assert config["inputs"] == config["features"]
    data = config["data"]
    assert data["frame_rate_hz"] == 25.0 and data["locations"] == {"7": 101}
    assert data["data_dir"] == str(Path(data["data_dir"]).resolve()) and data["label_source"].startswith("automatic")
    roadmap = Path(data["roadmaps"]["101"]["path"])
    assert data["roadmaps"]["101"]["sha256"] == hashlib.sha256(roadmap.read_bytes()).hexdigest()
    assert config["preset"] == "paper" and config["seed"] == 0 and config["project_version"] and config["created"].endswith("+00:00")
    first_line = result.stderr.splitlines()[0]
    assert first_line.startswith("preset paper: the paper exactly") and first_line.endswith(
        "; your flags set --features 7, --layers 1, --units 8, --epochs 2"
    ), first_line
    assert config["architecture"]["layers"] == 1 and config["architecture"]["activation"] == "relu"
    assert len(config["normalisation"]["mean"]) == 7
    assert config["data"]["train_recordings"] == [7] and config["data"]["test_recordings"] == [8]
    metrics = json.loads((out / "metrics.json").read_text())
    test = metrics["test"]
    for key in ("accuracy", "macro_f1", "precision", "recall", "loss", "per_class", "confusion", "earliness"):
        assert key in test
    assert sum(map(sum, test["confusion"])) == test["n"] > 0
    assert [b["to_s"] for b in test["earliness"]][-1] is None
    assert sum(b["n"] for b in test["earliness"]) == test["n"]
    assert set(metrics["baselines"]) == {"majority", "kinematic", "trees"}
    assert set(metrics["baselines"]["trees"]) >= set(metrics["test"]) - {"recordings"}
    assert len(json.loads((out / "history.json").read_text())) == 2


@pytest.mark.slow
def test_evaluate_rewrites_test_metrics(trained_model, small_dataset_dir: Path) -> None:
    out, _ = trained_model
    before = json.loads((out / "metrics.json").read_text())
    result = _cli("evaluate", "--model", str(out), "--data", str(small_dataset_dir), "--test", "8")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == "note: Location 102 was never seen in training: expect lower accuracy than on a known junction."
    assert lines[1].startswith("test: ") and "baseline trees: accuracy" in result.stdout
    after = json.loads((out / "metrics.json").read_text())
    assert after["test"]["accuracy"] == pytest.approx(before["test"]["accuracy"])
    assert after["test"]["recordings"] == [8]
    # Each stage is said as it starts, on stderr, with the time since the start.
    stages = [re.sub(r"^\[ *[\d.]+ s\] ", "", line) for line in result.stderr.splitlines() if re.match(r"^\[ *[\d.]+ s\] ", line)]
    assert stages[0] == "labelling test recordings 8", stages
    assert re.fullmatch(r"predicting [\d,]+ test windows", stages[1]), stages
    # The baselines training fitted are in the model folder: no training recording is read again.
    assert stages[2:] == ["scoring the baselines (majority, kinematic, trees) fitted on the model's training windows", "done"], stages
    assert lines[-1] == "labels: automatic (RLA, GTL, VFA)", "the label source closes the report"

    # On its own training recording the scores are flagged, and --test is what is evaluated.
    on_train = _cli("evaluate", "--model", str(out), "--data", str(small_dataset_dir), "--test", "7", "--no-write")
    assert on_train.returncode == 0, on_train.stderr
    assert "note: Recording 07 was used to train this model: its scores are not a held-out test." in on_train.stdout
    assert "never seen" not in on_train.stdout
    windows = int(on_train.stdout.split("test: ", 1)[1].split(" windows")[0])
    assert windows != after["test"]["n"], "recording 07 has other windows than 08"
    assert json.loads((out / "metrics.json").read_text())["test"]["recordings"] == [8], "--no-write leaves metrics.json"


@pytest.mark.slow
def test_evaluate_reports_a_corrupt_model_in_one_line(trained_model, small_dataset_dir: Path, tmp_path: Path) -> None:
    out, _ = trained_model
    broken = tmp_path / "broken"
    broken.mkdir()
    for path in out.iterdir():
        (broken / path.name).write_bytes(path.read_bytes())
    (broken / "weights.safetensors").write_bytes(b"not weights")
    result = _cli("evaluate", "--model", str(broken), "--data", str(small_dataset_dir), "--test", "8")
    assert result.returncode == 1
    assert result.stderr.count("\n") == 1 and "corrupt" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.slow
def test_train_rejects_bad_settings_and_missing_roadmaps(small_dataset_dir: Path, tmp_path: Path) -> None:
    result = _cli("train", "--data", str(small_dataset_dir), "--train", "7", "--test", "8", "--out", str(tmp_path / "m"), "--dropout", "2")
    assert result.returncode == 1 and "Invalid training setting: dropout must be 0 to 0.9, got 2.0" in result.stderr
    result = _cli("train", "--data", str(small_dataset_dir), "--train", "7,x", "--test", "8", "--out", str(tmp_path / "m"))
    assert result.returncode == 2 and "expected comma-separated recording ids" in result.stderr
    (tmp_path / "data").mkdir()
    for path in small_dataset_dir.glob("07_*"):
        (tmp_path / "data" / path.name).write_bytes(path.read_bytes())
    result = _cli("train", "--data", str(tmp_path / "data"), "--train", "7", "--test", "7", "--out", str(tmp_path / "m"))
    assert result.returncode == 1 and "Recording 07 is both a training and a test recording" in result.stderr
    for path in small_dataset_dir.glob("08_*"):
        (tmp_path / "data" / path.name).write_bytes(path.read_bytes())
    result = _cli("train", "--data", str(tmp_path / "data"), "--train", "7", "--test", "8", "--out", str(tmp_path / "m"))
    assert result.returncode == 1 and "No roadmap for location 101" in result.stderr
    assert "unexpected" not in result.stderr


@pytest.mark.slow
def test_ablate_runs_chosen_variants_and_writes_tables(small_dataset_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "ablation"
    result = _cli(
        "ablate",
        "--data",
        str(small_dataset_dir),
        "--train",
        "7",
        "--test",
        "8",
        "--out",
        str(out),
        "--epochs",
        "1",
        "--only",
        "base,features_11,tanh,random_window_split",
        "--jobs",
        "2",
    )
    assert result.returncode == 0, result.stderr
    results = pd.read_csv(out / "results.csv")
    assert results["variant"].tolist() == ["features_11", "base", "tanh", "random_window_split"]
    base = results.set_index("variant")
    assert base.loc["features_11", "test_accuracy"] == base.loc["base", "test_accuracy"], "features_11 is the base model"
    markdown = (out / "results.md").read_text()
    assert "| Test Accuracy |" in markdown and "Published in the paper" in markdown and "0.9151" in markdown
    # Our own tables (each above its "Published in the paper" one) carry our numbers, not blanks.
    ours_cells, in_ours = [], False
    for line in markdown.splitlines():
        in_ours = True if line.startswith("## Experiment") else (False if line.startswith("Published in the paper") else in_ours)
        if in_ours and line.startswith("| Test Accuracy |"):
            ours_cells += [cell.strip() for cell in line.strip("|").split("|")[1:]]
    assert ours_cells and "–" not in ours_cells
    tabled = results[results["variant"] != "random_window_split"]
    assert sorted(ours_cells) == sorted(f"{accuracy:.4f}" for accuracy in tabled["test_accuracy"])
    assert "random windows" in markdown
    assert (out / "runs" / "tanh_s0" / "curves.png").is_file()
    bad = _cli("ablate", "--data", str(small_dataset_dir), "--train", "7", "--test", "8", "--out", str(out), "--only", "bogus")
    assert bad.returncode == 1 and "Unknown variant(s) bogus" in bad.stderr


@pytest.mark.slow
def test_export_carries_decisions_and_import_restores_them(small_dataset_dir: Path, tmp_path: Path) -> None:
    from intent_core.labelling import read_labels_csv
    from intent_core.store import LabelStore

    store_path = tmp_path / "labels.sqlite"
    out = tmp_path / "labels.csv"
    first = _cli("export", "--data", str(small_dataset_dir), "--recording", "7", "--out", str(out), "--store", str(store_path))
    assert first.returncode == 0, first.stderr
    store = LabelStore(store_path)
    track = int(store.table(7).query("excluded == ''")["track_id"].iloc[0])
    store.decide(7, track, expected_version=store.get(7, track).version, annotator="ana", maneuver="u_turn")
    frames_out = tmp_path / "frames.csv"
    again = _cli(
        "export",
        "--data",
        str(small_dataset_dir),
        "--recording",
        "7",
        "--out",
        str(out),
        "--frames-out",
        str(frames_out),
        "--store",
        str(store_path),
    )
    assert again.returncode == 0 and "1 with a human decision" in again.stdout
    labels = read_labels_csv(out).set_index("trackId")
    assert labels.loc[track, "maneuver"] == "u_turn" and labels.loc[track, "status"] == "corrected"
    frames = pd.read_csv(frames_out, keep_default_na=False)
    assert (frames.loc[frames["trackId"] == track, "maneuver"] == "u_turn").all()
    copy = tmp_path / "copy.sqlite"
    restored = _cli("import", "--labels", str(out), "--store", str(copy))
    assert restored.returncode == 0, restored.stderr
    pd.testing.assert_frame_equal(LabelStore(copy).labels(7), store.labels(7))
    both = _cli(
        "export", "--data", str(small_dataset_dir), "--all", "--out", str(out), "--frames-out", str(frames_out), "--store", str(store_path)
    )
    assert both.returncode == 1 and "--frames-out writes one recording" in both.stderr


@pytest.mark.slow
def test_train_and_ablate_refuse_a_non_empty_out_folder_unless_forced(trained_model, small_dataset_dir: Path, tmp_path: Path) -> None:
    model_dir, _ = trained_model
    before = {path.name: path.read_bytes() for path in model_dir.iterdir()}
    tiny = ("--epochs", "1", "--layers", "1", "--units", "4", "--features", "5")
    refused = _cli("train", "--data", str(small_dataset_dir), "--train", "7", "--test", "8", "--out", str(model_dir), *tiny)
    assert refused.returncode == 1 and "is not empty" in refused.stderr and "--force" in refused.stderr
    assert {path.name: path.read_bytes() for path in model_dir.iterdir()} == before, "the existing model is untouched"

    foreign = tmp_path / "holds_other_files"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("mine")
    forced = _cli("train", "--data", str(small_dataset_dir), "--train", "7", "--test", "8", "--out", str(foreign), *tiny, "--force")
    assert forced.returncode == 0, forced.stderr
    assert sorted(p.name for p in foreign.iterdir()) == [
        "baselines.safetensors",
        "config.json",
        "curves.png",
        "history.json",
        "metrics.json",
        "weights.safetensors",
    ]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "no staging folder left behind"

    refused = _cli("ablate", "--data", str(small_dataset_dir), "--train", "7", "--test", "8", "--out", str(model_dir), "--only", "base")
    assert refused.returncode == 1 and "is not empty" in refused.stderr


@pytest.mark.slow
def test_presets_fill_the_settings_and_flags_override_them(small_dataset_dir: Path, tmp_path: Path) -> None:
    bogus = _cli(
        "train", "--data", str(small_dataset_dir), "--train", "7", "--test", "8", "--out", str(tmp_path / "x"), "--preset", "bogus"
    )
    assert bogus.returncode == 1 and bogus.stderr.strip() == "error: Unknown preset 'bogus' (the presets are paper, best, transfer)."
    out = tmp_path / "best"
    result = _cli(
        "train", "--data", str(small_dataset_dir), "--train", "7", "--test", "8", "--out", str(out),
        "--preset", "best", "--epochs", "1", "--layers", "1", "--units", "8",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    config = json.loads((out / "config.json").read_text())
    from intent_core.model.presets import PRESETS

    best = PRESETS["best"].settings
    assert config["preset"] == "best"
    assert config["window"]["encoding"] == best.window.encoding != "raw"
    assert config["window"]["stride_frames"] == best.window.stride_frames
    assert config["architecture"]["dropout"] == best.architecture.dropout
    assert (config["architecture"]["layers"], config["architecture"]["units"], config["training"]["epochs"]) == (1, 8, 1)
    assert config["training"]["monitor"] == best.training.monitor
    assert len(config["inputs"]) == config["architecture"]["input_size"] > len(config["features"])


@pytest.mark.slow
def test_a_model_saved_before_provenance_loads_with_a_note(trained_model, small_dataset_dir: Path, tmp_path: Path) -> None:
    """An old config.json (no frame rate, no provenance, no encoding): loads, assumes 25 Hz, says so."""
    import shutil

    from intent_core.data import load_recording
    from intent_core.experiments import model_data_notes
    from intent_core.model.checkpoint import IntentModel

    out, _ = trained_model
    old = tmp_path / "old-model"
    shutil.copytree(out, old)
    config = json.loads((old / "config.json").read_text())
    for key in ("encoding", "frame_rate_hz", "window_s", "stride_s"):
        config["window"].pop(key)
    config["data"] = {"train_recordings": [7], "test_recordings": [8]}
    for key in ("inputs", "preset", "seed", "created", "project_version"):
        config.pop(key)
    (old / "config.json").write_text(json.dumps(config))
    model = IntentModel.load(old)
    assert model.window.frame_rate_hz == 25.0 and model.window.encoding == "raw"
    notes = model_data_notes(model, small_dataset_dir, [load_recording(small_dataset_dir, 8, use_cache=False)])
    assert notes == ["This model predates provenance records: frame rate assumed 25 Hz, training data unknown."]
    result = _cli("evaluate", "--model", str(old), "--data", str(small_dataset_dir), "--test", "8", "--no-write")
    assert result.returncode == 0 and result.stdout.splitlines()[0] == f"note: {notes[0]}"


@pytest.mark.slow
def test_an_ensemble_averages_its_members(small_dataset_dir: Path, tmp_path: Path) -> None:
    import numpy as np

    from intent_core.model.checkpoint import IntentModel
    from intent_core.model.network import predict_proba

    out = tmp_path / "ensemble"
    result = _cli(
        "train", "--data", str(small_dataset_dir), "--train", "7", "--test", "8", "--out", str(out),
        "--ensemble", "2", "--epochs", "1", "--layers", "1", "--units", "8", "--features", "5",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    config = json.loads((out / "config.json").read_text())
    assert config["ensemble_members"] == ["members/1"] and config["training"]["ensemble"] == 2
    member = json.loads((out / "members" / "1" / "config.json").read_text())
    assert member["training"]["seed"] == config["training"]["seed"] + 1
    model = IntentModel.load(out)
    alone = IntentModel.load(out / "members" / "1")
    windows = np.random.default_rng(0).normal(size=(6, 20, 5)).astype(np.float32) * 3
    first = predict_proba(model.network, model.prepare(windows))
    np.testing.assert_allclose(model.predict_raw(windows), (first + alone.predict_raw(windows)) / 2, atol=1e-6)
    assert json.loads((out / "metrics.json").read_text())["ensemble"] == 2
