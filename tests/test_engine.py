"""The engine's choices and faults that need no Ray session: configs, addresses, progress."""

from __future__ import annotations

import socket
import time
from pathlib import Path

import pytest

from intent_core.cli import main
from intent_core.engine import EngineConfig, EngineError, Progress, check_reachable, format_duration, resolve_address
from intent_core.errors import IntentError
from intent_core.experiments.specs import AblationJobSpec


def test_an_engine_config_round_trips_and_names_a_bad_value() -> None:
    for config in (EngineConfig(), EngineConfig("ray"), EngineConfig("ray", "10.0.0.5:6379", ship_data=True)):
        assert EngineConfig.from_dict(config.to_dict()) == config
    assert EngineConfig.from_dict({}) == EngineConfig("local")
    with pytest.raises(ValueError, match="engine must be one of local, ray, got 'spark'"):
        EngineConfig("spark")
    with pytest.raises(ValueError, match="--address needs --engine ray"):
        EngineConfig("local", "10.0.0.5:6379")
    with pytest.raises(ValueError, match="--ship-data needs --engine ray"):
        EngineConfig("local", ship_data=True)


def test_an_ablation_spec_keeps_its_engine_through_json() -> None:
    spec = AblationJobSpec("d", (1,), (2,), out_dir="o", engine="ray", address="h:6379", ship_data=True, gpus_per_run=0.25)
    assert AblationJobSpec.from_dict(spec.to_dict()) == spec
    assert spec.engine_config == EngineConfig("ray", "h:6379", True)
    older = {key: value for key, value in spec.to_dict().items() if key not in ("engine", "address", "ship_data", "gpus_per_run")}
    assert AblationJobSpec.from_dict(older).engine_config == EngineConfig()
    with pytest.raises(ValueError, match=r"gpus_per_run must be in \[0, 1\].*got 1.5"):
        AblationJobSpec("d", (1,), (2,), out_dir="o", engine="ray", gpus_per_run=1.5)


def test_progress_counts_and_estimates_the_time_left_from_the_mean_so_far() -> None:
    assert Progress(0, 10, 5.0).eta_s is None
    assert Progress(2, 10, 60.0).eta_s == pytest.approx(240.0)
    assert Progress(2, 10, 60.0, failed=1).describe() == "2/10 done, 1 failed, about 4 min left"
    assert Progress(10, 10, 600.0).describe() == "10/10 done"
    assert [format_duration(s) for s in (45, 89.4, 240, 7500)] == ["45 s", "89 s", "4 min", "2 h 05 min"]


def _closed_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def test_an_unreachable_address_is_one_sentence_well_within_the_timeout(small_dataset_dir: Path, tmp_path: Path, capsys) -> None:
    address = f"127.0.0.1:{_closed_port()}"
    started = time.monotonic()
    status = main(
        ["ablate", "--data", str(small_dataset_dir), "--train", "7", "--test", "8", "--out", str(tmp_path / "a"), "--engine", "ray",
         "--address", address, "--epochs", "1"]
    )  # fmt: skip
    stderr = capsys.readouterr().err
    assert time.monotonic() - started < 30, "answered before the 30 s connect timeout"
    assert status == 1
    assert stderr == (
        f"error: Cannot reach the Ray cluster at {address} (connection refused): is `ray start --head` running there, "
        "and is the port open?\n"
    )
    assert not (tmp_path / "a" / "results.csv").exists()


def test_addresses_resolve_from_the_flag_the_environment_or_the_last_started_cluster(tmp_path: Path, monkeypatch) -> None:
    import intent_core.engine as engine

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    assert resolve_address(None) is None
    monkeypatch.setenv("RAY_ADDRESS", "head:6379")
    assert resolve_address(None) == "head:6379"
    assert resolve_address("other:6379") == "other:6379"
    current = tmp_path / "ray_current_cluster"
    monkeypatch.setattr(engine, "RAY_CURRENT_CLUSTER_FILE", current)
    with pytest.raises(EngineError, match="--address auto found no Ray cluster started on this machine"):
        resolve_address("auto")
    current.write_text("10.1.2.3:6379\n")
    assert resolve_address("auto") == "10.1.2.3:6379"
    with pytest.raises(EngineError, match="'head:port' is not HOST:PORT"):
        check_reachable("head:port", timeout_s=1)


def test_engine_flags_without_ray_or_without_all_are_one_sentence(small_dataset_dir: Path, tmp_path: Path, capsys) -> None:
    base = ["label", "--data", str(small_dataset_dir), "--out", str(tmp_path / "x.csv")]
    assert main([*base, "--recording", "7", "--engine", "ray"]) == 1
    assert "use them with --all" in capsys.readouterr().err
    assert main([*base, "--all", "--ship-data"]) == 1
    assert capsys.readouterr().err == (
        "error: --ship-data needs --engine ray (the local engine runs here and reads the data folder), got engine 'local'.\n"
    )
    ablate = ["ablate", "--data", str(small_dataset_dir), "--train", "7", "--test", "8", "--out", str(tmp_path / "a")]
    assert main([*ablate, "--gpus-per-run", "0.5"]) == 1
    assert capsys.readouterr().err == "error: --gpus-per-run needs --engine ray, got --engine local.\n"


def test_label_all_on_the_local_engine_writes_a_csv_per_recording_and_a_summary(small_dataset_dir: Path, tmp_path: Path, capsys) -> None:
    import pandas as pd

    out = tmp_path / "all"
    assert main(["label", "--data", str(small_dataset_dir), "--all", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "labelling 2 recording(s)" in printed and "[2/2 done] recording 08" in printed
    for recording in (7, 8):
        single = tmp_path / f"{recording}.csv"
        assert main(["label", "--data", str(small_dataset_dir), "--recording", str(recording), "--out", str(single)]) == 0
        assert (out / f"{recording:02d}_labels.csv").read_bytes() == single.read_bytes()
    summary = pd.read_csv(out / "summary.csv", keep_default_na=False)
    labels = pd.read_csv(out / "07_labels.csv", keep_default_na=False)
    kept = labels[labels["excluded"] == ""]
    assert summary["recordingId"].tolist() == [7, 8]
    assert summary.loc[0, "tracks"] == len(labels) and summary.loc[0, "kept"] == len(kept)
    assert summary.loc[0, "maneuver.left"] == (kept["maneuver"] == "left").sum()
    assert summary["error"].tolist() == ["", ""]


def test_label_all_reports_a_recording_without_a_roadmap_and_labels_the_rest(small_dataset_dir: Path, tmp_path: Path, capsys) -> None:
    import shutil

    import pandas as pd

    data = tmp_path / "data"
    shutil.copytree(small_dataset_dir, data)
    (data / "location_102.roadmap.json").unlink()
    out = tmp_path / "all"
    assert main(["label", "--data", str(data), "--all", "--out", str(out), "--workspace", str(tmp_path / "ws")]) == 1
    stderr = capsys.readouterr().err
    assert stderr.startswith("error: 1 recording(s) failed: 08: No roadmap for location 102")
    summary = pd.read_csv(out / "summary.csv", keep_default_na=False)
    assert summary["error"].str.startswith("No roadmap for location 102").tolist() == [False, True]
    assert summary.loc[1, "tracks"] == "", "a failed recording's counts are empty, not zero"
    assert (out / "07_labels.csv").is_file() and not (out / "08_labels.csv").exists()


def test_a_label_task_with_shipped_files_labels_like_the_folder(small_dataset_dir: Path, tmp_path: Path) -> None:
    from dataclasses import replace

    import pandas as pd

    from intent_core.labelling.batch import _label_task, plan_label_tasks

    shipped = plan_label_tasks(small_dataset_dir, dataset=None, workspace=tmp_path / "ws", roadmap=None, ship_data=True)
    assert [task.recording_id for task in shipped] == [7, 8]
    assert set(shipped[0].files or {}) >= {"07_tracks.csv", "07_tracksMeta.csv", "07_recordingMeta.csv"}
    from_files, _ = _label_task(replace(shipped[0], data_dir=str(tmp_path / "not_here")))
    from_folder, _ = _label_task(replace(shipped[0], files=None))
    pd.testing.assert_frame_equal(from_files, from_folder)


def test_a_run_on_a_node_comes_back_whole_and_names_the_drivers_files(small_dataset_dir: Path, tmp_path: Path) -> None:
    """The Ray task's body, in-process: trained from shipped bytes in a scratch folder, sent back
    as the row and the folder's files, written on the driver with the driver's paths."""
    import json
    from dataclasses import replace

    from intent_core.experiments.ablation import _receive_run, _Run, _run_on_node, ship_data
    from intent_core.experiments.variants import VARIANTS

    spec = AblationJobSpec(
        data_dir=str(small_dataset_dir), train_ids=(7,), test_ids=(8,), workspace=str(tmp_path / "ws"), out_dir=str(tmp_path / "out"),
        epochs=1, only=("base",), engine="ray", ship_data=True,
    )  # fmt: skip
    shipped = ship_data(spec)
    assert sorted(shipped.roadmaps) == ["101_location_101.roadmap.json", "102_location_102.roadmap.json"]
    run = _Run(spec, next(v for v in VARIANTS if v.name == "base"), 0, 1, str(tmp_path / "out" / "runs" / "base_s0"))
    row, files = _run_on_node(run, shipped)
    assert {"config.json", "metrics.json", "weights.safetensors", "history.json"} <= set(files)
    _receive_run(files, run, shipped)
    folder = tmp_path / "out" / "runs" / "base_s0"
    metrics = json.loads((folder / "metrics.json").read_text())
    assert row["test_accuracy"] == metrics["test"]["accuracy"] and row["epochs"] == 1
    data = json.loads((folder / "config.json").read_text())["data"]
    assert data["data_dir"] == str(small_dataset_dir.resolve()) and data["shipped_to_nodes"] is True
    assert data["roadmaps"]["101"]["path"] == str((small_dataset_dir / "location_101.roadmap.json").resolve())
    elsewhere = replace(spec, data_dir=str(tmp_path / "gone"), ship_data=False)
    with pytest.raises(IntentError, match="is not visible on node"):
        _run_on_node(replace(run, spec=elsewhere), None)
