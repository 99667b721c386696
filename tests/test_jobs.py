"""The background job runner: start, progress, cancel, failure, one job at a time."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from intent_core.jobs import STATE_CANCELLED, STATE_DONE, STATE_FAILED, JobBusyError, JobManager, JobStatus
from intent_core.model.settings import TrainConfig, WindowConfig
from tests.fakes.waiting import wait_until


def _train_spec(data_dir: Path, out_dir: Path, epochs: int) -> dict:
    return {
        "data_dir": str(data_dir),
        "train_ids": [7],
        "test_ids": [8],
        "out_dir": str(out_dir),
        "window": WindowConfig(feature_set="5").to_dict(),
        "training": TrainConfig(epochs=epochs, batch_size=8).to_dict(),
        "architecture": {"layers": 1, "units": 8},
    }


def _wait(manager: JobManager, job_id: str, timeout_s: float = 180.0) -> JobStatus:
    wait_until(lambda: manager.get(job_id).finished, timeout_s, f"job {job_id} to finish")
    return manager.get(job_id)


@pytest.mark.slow
def test_training_job_reports_progress_and_saves_the_model(small_dataset_dir: Path, workspace: Path) -> None:
    manager = JobManager(workspace)
    out = workspace / "models" / "tiny"
    started = manager.start("train", _train_spec(small_dataset_dir, out, epochs=2), name="tiny")
    assert manager.active() is not None and manager.active().job_id == started.job_id
    status = _wait(manager, started.job_id)
    assert status.state == STATE_DONE, status.error
    assert [record["epoch"] for record in status.history] == [1, 2]
    assert status.progress == 1.0 and status.result["model_dir"] == str(out)
    assert (out / "weights.safetensors").is_file() and (out / "metrics.json").is_file()
    assert manager.active() is None


@pytest.mark.slow
def test_one_job_at_a_time_and_cancel(small_dataset_dir: Path, workspace: Path) -> None:
    manager = JobManager(workspace)
    long_job = manager.start("train", _train_spec(small_dataset_dir, workspace / "models" / "long", epochs=400), name="long")
    with pytest.raises(JobBusyError, match="long \\(train\\) is still running"):
        manager.start("train", _train_spec(small_dataset_dir, workspace / "models" / "other", epochs=1))
    wait_until(lambda: bool(manager.get(long_job.job_id).history), 120, "the long job's first epoch")
    manager.cancel(long_job.job_id)
    status = _wait(manager, long_job.job_id)
    assert status.state == STATE_CANCELLED
    assert 1 <= len(status.history) < 400
    assert manager.active() is None


@pytest.mark.slow
def test_a_failing_job_reports_one_sentence(workspace: Path, tmp_path: Path) -> None:
    manager = JobManager(workspace)
    job = manager.start("train", _train_spec(tmp_path / "missing", workspace / "models" / "x", epochs=1))
    status = _wait(manager, job.job_id)
    assert status.state == STATE_FAILED
    assert "does not exist" in status.error and "\n" not in status.error


def test_a_dead_worker_is_reported_as_failed(workspace: Path) -> None:
    manager = JobManager(workspace)
    folder = manager.root / "dead"
    folder.mkdir()
    JobStatus(job_id="dead", folder=folder, kind="train", state="running", pid=2**22 + 12345, created="2026-01-01T00:00:00+00:00").write()
    status = manager.get("dead")
    assert status.state == STATE_FAILED and "stopped unexpectedly" in status.error
    assert manager.active() is None
    with pytest.raises(ValueError, match="Unknown job kind 'bake'"):
        manager.start("bake", {})


def test_two_sessions_racing_to_start_get_one_job(workspace: Path, monkeypatch) -> None:
    """Check-then-create under one lock: with the check made slow, two threads still get one job."""
    import subprocess
    import sys
    import threading

    import intent_core.jobs as jobs

    sleepers: list[subprocess.Popen] = []
    real_popen = subprocess.Popen

    def fake_worker(args, **kwargs):
        sleepers.append(real_popen([sys.executable, "-c", "import time; time.sleep(60)"], **kwargs))
        return sleepers[-1]

    monkeypatch.setattr(jobs.subprocess, "Popen", fake_worker)
    slow_active = JobManager.active

    def active(self):
        found = slow_active(self)
        time.sleep(0.3)  # both threads would pass this check before either creates its job
        return found

    monkeypatch.setattr(JobManager, "active", active)
    manager = JobManager(workspace)
    outcomes: list[str] = []

    def start() -> None:
        try:
            manager.start("train", {"data_dir": "x"}, name="race")
            outcomes.append("started")
        except JobBusyError:
            outcomes.append("busy")

    threads = [threading.Thread(target=start) for _ in range(2)]
    try:
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=30)
        assert sorted(outcomes) == ["busy", "started"]
        assert len(manager.jobs()) == 1
    finally:
        for sleeper in sleepers:
            sleeper.kill()
            sleeper.wait()


@pytest.mark.slow
def test_a_stale_start_lock_of_a_dead_process_is_taken_over(workspace: Path, monkeypatch) -> None:
    import subprocess
    import sys

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    manager = JobManager(workspace)
    (manager.root / "start.lock").write_text(str(dead.pid))
    started = manager.start("train", {"kind_of": "nothing"}, name="after a crash")
    assert started.name == "after a crash"
    assert not (manager.root / "start.lock").exists()
    _wait(manager, started.job_id)  # the spec is incomplete: the worker fails fast


def test_a_job_says_how_long_it_has_been_running(tmp_path: Path) -> None:
    from datetime import UTC, datetime

    status = JobStatus(job_id="j", folder=tmp_path, kind="ablate", state="running", created="2026-12-18T10:00:00+00:00")
    assert status.running_for_s(datetime(2026, 12, 18, 10, 1, 5, tzinfo=UTC)) == 65.0
    assert status.running_for_s(datetime(2026, 12, 18, 9, 0, tzinfo=UTC)) == 0.0, "a clock set back reads as just started"
    assert JobStatus(job_id="j", folder=tmp_path, kind="ablate", state="running", created="").running_for_s() is None


def test_a_pid_given_to_another_process_is_not_the_job(workspace: Path) -> None:
    """#32: after a crash or a reboot the pid in status.json may belong to another process; the
    job then counted as running forever and no new job could start."""
    import os

    from intent_core.jobs import process_identity

    manager = JobManager(workspace)
    for job_id, identity in (("reused", "another-boot:12345"), ("ours", process_identity(os.getpid()))):
        folder = manager.root / job_id
        folder.mkdir()
        JobStatus(job_id=job_id, folder=folder, kind="train", state="running", pid=os.getpid(), pid_identity=identity).write()
    reused = manager.get("reused")
    assert reused.state == STATE_FAILED and "stopped unexpectedly" in reused.error
    assert manager.get("ours").state == "running", "the same process (this one) still counts"
    assert identity is not None and identity.count(":") == 1


def test_a_cancel_after_the_last_epoch_keeps_the_model_and_says_so(workspace: Path, monkeypatch) -> None:
    """#32: it said "cancelled" while the model was saved and listed."""
    import json

    import intent_core.jobs as jobs

    folder = JobManager(workspace).root / "late"
    folder.mkdir()
    (folder / "spec.json").write_text(json.dumps({"kind": "train", **_train_spec(workspace, workspace / "models" / "m", epochs=1)}))
    JobStatus(job_id="late", folder=folder, kind="train", state="queued").write()

    def trained_then_cancelled(spec, status, cancelled) -> dict:
        (folder / "cancel").touch()  # pressed while the model was being saved
        return {"model_dir": spec.out_dir, "cancelled": False}

    monkeypatch.setattr(jobs, "_train", trained_then_cancelled)
    monkeypatch.setattr(jobs, "configure_torch", lambda **_: 1)
    monkeypatch.setattr(jobs, "run_in_background", lambda: None)
    assert jobs.run_job(folder) == 0
    status = JobStatus.read(folder)
    assert status.state == STATE_DONE and "the cancel came after the last epoch, the model is kept" in status.message


def test_an_ablations_progress_counts_the_epochs_of_the_runs_under_way(tmp_path: Path) -> None:
    """#29: the bar stayed empty until the first run ended; the runs under way now count by epoch."""
    import json

    from intent_core.experiments.ablation import sweep_progress

    notes = tmp_path / "runs" / ".progress"
    assert sweep_progress(tmp_path, 0) is None, "no plan written: nothing to say"
    notes.mkdir(parents=True)
    (notes / "total").write_text("4")
    assert sweep_progress(tmp_path, 0) == 0.0
    (notes / "base_s0.json").write_text(json.dumps({"epoch": 2, "epochs": 4}))
    (notes / "tanh_s0.json").write_text(json.dumps({"epoch": 1, "epochs": 10}))
    (notes / "half_written.json").write_text('{"epoch": ')
    assert sweep_progress(tmp_path, 1) == pytest.approx((1 + 2 / 4 + 1 / 10) / 4)
    (notes / "total").write_text("zero")
    assert sweep_progress(tmp_path, 1) is None
