"""The Ray engine on a local Ray instance (2 CPUs): the same outputs as the local engine, a killed
worker retried once, a failure reported, Ctrl+C cancelling what still runs."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from intent_core.cli import main
from intent_core.engine import RayRun, TaskResources
from intent_core.experiments.ablation import run_ablation
from intent_core.experiments.specs import AblationJobSpec
from tests.fakes.waiting import wait_until

pytestmark = [pytest.mark.slow, pytest.mark.ray]

RAY_CPUS = 2


@pytest.fixture(scope="module")
def ray_instance():
    """One local Ray instance for the module; the engine uses an open session as it is."""
    import ray

    ray.init(num_cpus=RAY_CPUS, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


def _attempt(item: tuple[str, str], _shared: object) -> str:
    """A task that records each attempt's process id: ``ok`` returns, ``raises`` raises, the others
    wait until the test kills them or releases the attempt."""
    name, folder_text = item
    folder = Path(folder_text)
    attempt = len(list(folder.glob(f"{name}.*.pid"))) + 1
    (folder / f"{name}.{attempt}.pid").write_text(str(os.getpid()))
    if name == "ok":
        return f"{name} after {attempt}"
    if name == "raises":
        raise ValueError(f"{name} broke on attempt {attempt}")
    deadline = time.monotonic() + 120
    while not (folder / f"{name}.{attempt}.release").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    return f"{name} after {attempt}"


def _pid_of(folder: Path, name: str, attempt: int) -> int:
    path = folder / f"{name}.{attempt}.pid"
    wait_until(path.exists, 60, f"attempt {attempt} of {name} to start")
    return int(path.read_text())


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state not in ("Z", "X")


def test_a_killed_task_is_retried_once_and_a_failing_one_is_reported_after_its_retry(ray_instance, tmp_path: Path) -> None:
    names = ["ok", "raises", "killed_once", "killed_twice"]

    def killer() -> None:
        os.kill(_pid_of(tmp_path, "killed_once", 1), signal.SIGKILL)
        (tmp_path / "killed_once.2.release").touch()
        os.kill(_pid_of(tmp_path, "killed_twice", 1), signal.SIGKILL)
        os.kill(_pid_of(tmp_path, "killed_twice", 2), signal.SIGKILL)

    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    seen: list[tuple[str, int, int]] = []
    outcomes = RayRun(_attempt, [(name, str(tmp_path)) for name in names], TaskResources(num_cpus=1)).run(
        ray_instance, lambda outcome, progress: seen.append((outcome.item[0], progress.done, progress.total))
    )
    thread.join(timeout=5)
    by_name = {outcome.item[0]: outcome for outcome in outcomes}
    assert by_name["ok"].result == "ok after 1" and by_name["ok"].ok
    assert by_name["raises"].error == "ValueError: raises broke on attempt 2", "one retry, then reported"
    assert by_name["killed_once"].result == "killed_once after 2"
    assert by_name["killed_twice"].result is None and "lost twice" in (by_name["killed_twice"].error or "")
    attempts = {name: len(list(tmp_path.glob(f"{name}.*.pid"))) for name in names}
    assert attempts == {"ok": 1, "raises": 2, "killed_once": 2, "killed_twice": 2}
    assert [(done, total) for _, done, total in seen] == [(1, 4), (2, 4), (3, 4), (4, 4)]


def test_ctrl_c_cancels_the_tasks_still_running(ray_instance, tmp_path: Path) -> None:
    items = [("ok", str(tmp_path)), ("slow_a", str(tmp_path)), ("slow_b", str(tmp_path))]

    def interrupt(outcome, _progress) -> None:
        raise KeyboardInterrupt

    # Both CPUs busy with the slow ones first, so that "ok" finishes third and interrupts them.
    run = RayRun(_attempt, items[1:] + items[:1], TaskResources(num_cpus=1))
    started = threading.Event()

    def release_ok_after_both_slow_started() -> None:
        _pid_of(tmp_path, "slow_a", 1), _pid_of(tmp_path, "slow_b", 1)
        started.set()
        (tmp_path / "slow_a.1.release").touch()  # slow_a ends, ok runs and interrupts; slow_b still runs

    threading.Thread(target=release_ok_after_both_slow_started, daemon=True).start()
    with pytest.raises(KeyboardInterrupt):
        run.run(ray_instance, interrupt)
    assert started.is_set()
    slow_b = _pid_of(tmp_path, "slow_b", 1)
    wait_until(lambda: not _alive(slow_b), 30, "the cancelled task's worker to stop")
    assert not (tmp_path / "slow_b.2.pid").exists(), "a cancelled task is not retried"


def _spec(data: Path, out: Path, workspace: Path, **engine) -> AblationJobSpec:
    return AblationJobSpec(
        data_dir=str(data), train_ids=(7,), test_ids=(8,), workspace=str(workspace), out_dir=str(out), epochs=1, seeds=1,
        only=("base", "tanh"), jobs=2, **engine,
    )  # fmt: skip


def test_a_ray_sweep_gives_the_local_engines_metrics_and_models_for_the_same_seeds(
    ray_instance, small_dataset_dir: Path, tmp_path: Path, clean_main: None
) -> None:
    local = run_ablation(_spec(small_dataset_dir, tmp_path / "local", tmp_path / "ws"))
    streamed: list[int] = []
    on_ray = run_ablation(
        _spec(small_dataset_dir, tmp_path / "ray", tmp_path / "ws", engine="ray", ship_data=True),
        on_done=lambda row, done, total: streamed.append(len(pd.read_csv(tmp_path / "ray" / "results.csv"))),
    )
    assert streamed == [1, 2], "the results table is rewritten as each run comes back"
    compared = [column for column in local.columns if column != "seconds"]
    pd.testing.assert_frame_equal(on_ray[compared], local[compared])
    assert on_ray["error"].tolist() == ["", ""]
    for run in ("base_s0", "tanh_s0"):
        local_run, ray_run = tmp_path / "local" / "runs" / run, tmp_path / "ray" / "runs" / run
        assert sorted(p.name for p in ray_run.iterdir()) == sorted(p.name for p in local_run.iterdir())
        assert (ray_run / "weights.safetensors").read_bytes() == (local_run / "weights.safetensors").read_bytes()
        shipped = json.loads((ray_run / "config.json").read_text())["data"]
        assert shipped["data_dir"] == str(small_dataset_dir.resolve()), "the driver's folder, not the node's scratch copy"
        assert shipped["roadmaps"]["101"]["path"] == str((small_dataset_dir / "location_101.roadmap.json").resolve())
    summary = json.loads((tmp_path / "ray" / "ablation.json").read_text())
    assert (summary["engine"], summary["runs_finished"], summary["runs_failed"], summary["complete"]) == ("ray", 2, 0, True)


def test_ctrl_c_during_a_ray_sweep_leaves_a_readable_partial_table(ray_instance, small_dataset_dir: Path, tmp_path: Path) -> None:
    def interrupt(row, done, total) -> None:
        raise KeyboardInterrupt

    out = tmp_path / "sweep"
    with pytest.raises(KeyboardInterrupt):
        run_ablation(_spec(small_dataset_dir, out, tmp_path / "ws", engine="ray"), on_done=interrupt)
    partial = pd.read_csv(out / "results.csv", keep_default_na=False)
    assert len(partial) == 1 and partial.loc[0, "variant"] in ("base", "tanh") and partial.loc[0, "error"] == ""
    summary = json.loads((out / "ablation.json").read_text())
    assert (summary["runs_planned"], summary["runs_finished"], summary["complete"]) == (2, 1, False)


def test_label_all_on_ray_writes_the_local_engines_csvs_and_imports_on_the_driver(
    ray_instance, small_dataset_dir: Path, tmp_path: Path, capsys
) -> None:
    from intent_core.store import LabelStore

    base = ["label", "--data", str(small_dataset_dir), "--all", "--workspace", str(tmp_path / "ws")]
    assert main([*base, "--out", str(tmp_path / "local")]) == 0
    assert main([*base, "--out", str(tmp_path / "ray"), "--engine", "ray", "--ship-data", "--import"]) == 0
    printed = capsys.readouterr().out
    assert "on the ray engine" in printed and "imported into" in printed
    for name in ("07_labels.csv", "08_labels.csv"):
        assert (tmp_path / "ray" / name).read_bytes() == (tmp_path / "local" / name).read_bytes()
    keep = [c for c in pd.read_csv(tmp_path / "local" / "summary.csv").columns if c != "seconds"]
    pd.testing.assert_frame_equal(
        pd.read_csv(tmp_path / "ray" / "summary.csv")[keep], pd.read_csv(tmp_path / "local" / "summary.csv")[keep]
    )
    stored = LabelStore(tmp_path / "ws" / "labels.sqlite").labels()
    from_csvs = pd.concat([pd.read_csv(tmp_path / "local" / name, keep_default_na=False) for name in ("07_labels.csv", "08_labels.csv")])
    assert sorted(zip(stored["recordingId"], stored["trackId"], stored["maneuver"].fillna(""), strict=True)) == sorted(
        zip(from_csvs["recordingId"], from_csvs["trackId"], from_csvs["maneuver"], strict=True)
    )


def test_the_cluster_command_reports_the_instances_resources(ray_instance, capsys) -> None:
    assert main(["cluster", "--json"]) == 0
    reported = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    resources = ray_instance.cluster_resources()
    assert reported == {
        "address": "local", "nodes": 1, "cpus": float(RAY_CPUS), "gpus": 0.0, "memory_gib": round(resources["memory"] / 2**30, 1),
    }  # fmt: skip


def test_runs_that_fail_on_the_nodes_are_rows_with_their_error_and_the_command_says_so(ray_instance, tmp_path: Path, capsys) -> None:
    import socket

    missing, out = tmp_path / "not_on_the_nodes", tmp_path / "sweep"
    argv = ["ablate", "--data", str(missing), "--train", "7", "--test", "8", "--out", str(out), "--epochs", "1", "--only", "base,tanh"]
    assert main([*argv, "--engine", "ray"]) == 1
    reason = (
        f"IntentError: The recordings folder {missing} is not visible on node {socket.gethostname()}: "
        "put it on a folder every node mounts at the same path, or pass --ship-data."
    )
    assert capsys.readouterr().err == f"error: 2 run(s) failed: base seed 0: {reason}; tanh seed 0: {reason}\n"
    table = pd.read_csv(out / "results.csv", keep_default_na=False)
    assert table[["variant", "seed", "error", "test_accuracy"]].values.tolist() == [["base", 0, reason, ""], ["tanh", 0, reason, ""]]
    summary = json.loads((out / "ablation.json").read_text())
    assert (summary["runs_finished"], summary["runs_failed"], summary["complete"]) == (0, 2, True)
    assert "| base model |" not in (out / "results.md").read_text(), "failed runs are left out of the tables"
