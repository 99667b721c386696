"""Long jobs (training, ablation) in a background worker process, one at a time.

Each job is a folder ``<workspace>/jobs/<job id>/`` holding ``spec.json`` (what to run),
``status.json`` (state, progress, epoch history, result or error; rewritten atomically by the
worker) and ``worker.log``. A ``cancel`` file asks the worker to stop after the current batch.
Because all state is on disk, a page rerun, a browser refresh or a restart of the app loses
nothing, and a worker that died is detected through its process id.

Run a job by hand: ``python -m intent_core.jobs JOB_DIR``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Final

from intent_core.errors import IntentError
from intent_core.experiments.specs import JOB_ABLATE, JOB_TRAIN, SPLIT_LOCATION, AblationJobSpec, JobSpec, TrainJobSpec, job_spec_from_dict
from intent_core.fileio import atomic_write_text
from intent_core.threads import configure_torch, run_in_background
from intent_core.workspace import Workspace

STATE_QUEUED: Final[str] = "queued"
STATE_RUNNING: Final[str] = "running"
STATE_DONE: Final[str] = "done"
STATE_FAILED: Final[str] = "failed"
STATE_CANCELLED: Final[str] = "cancelled"
FINISHED_STATES: Final[frozenset[str]] = frozenset({STATE_DONE, STATE_FAILED, STATE_CANCELLED})
JOB_KINDS: Final[tuple[str, ...]] = (JOB_TRAIN, JOB_ABLATE)


START_LOCK_FILE: Final[str] = "start.lock"
LOCK_WAIT_S: Final[float] = 10.0
HEARTBEAT_S: Final[float] = 2.0
"""How often an ablation job adds the epochs of the runs under way to its progress."""


class JobBusyError(IntentError):
    """Another job is still running."""


@contextmanager
def _exclusive_lock(path: Path) -> Iterator[None]:
    """An O_EXCL lock file holding the owner's pid; a lock left by a dead process is taken over."""
    deadline = time.monotonic() + LOCK_WAIT_S
    while True:
        try:
            descriptor = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                owner = int(path.read_text(encoding="ascii").strip() or 0)
            except (OSError, ValueError):
                owner = 0  # being written this instant, or garbage: judged again below
            if owner and not _pid_alive(owner):
                _take_over_stale(path, owner)
                continue
            if time.monotonic() > deadline:
                raise JobBusyError(
                    f"Another session is starting a job (lock {path} held by process {owner or 'unknown'}): try again."
                ) from None
            time.sleep(0.05)
            continue
        with os.fdopen(descriptor, "w", encoding="ascii") as handle:
            handle.write(str(os.getpid()))
        break
    try:
        yield
    finally:
        with suppress(FileNotFoundError):
            path.unlink()


def _take_over_stale(path: Path, owner: int) -> None:
    """Remove a dead owner's lock, unless another process replaced it in the meantime."""
    with suppress(OSError, ValueError):
        if int(path.read_text(encoding="ascii").strip() or 0) == owner:
            path.unlink()


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _write_json(path: Path, data: dict[str, Any]) -> None:
    atomic_write_text(path, json.dumps(data, indent=2))


def process_identity(pid: int) -> str | None:
    """What tells process ``pid`` from a later one given the same number: the boot and the
    process's start time in clock ticks (Linux /proc; None where that cannot be read)."""
    try:
        with open("/proc/sys/kernel/random/boot_id", encoding="ascii") as boot, open(f"/proc/{pid}/stat", encoding="ascii") as stat:
            return f"{boot.read().strip()}:{stat.read().rsplit(') ', 1)[1].split()[19]}"
    except (OSError, IndexError):
        return None


def _job_alive(pid: int | None, identity: str | None) -> bool:
    """Whether the process that ran a job still runs: its pid, and (where recorded) the same
    process, not another one that was given the pid after a crash or a reboot."""
    if not _pid_alive(pid):
        return False
    return identity is None or process_identity(int(pid or 0)) in (identity, None)


def _pid_alive(pid: int | None) -> bool:
    if not pid:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # A finished child that was not reaped yet is a zombie: not alive for our purposes.
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as stat:
            return stat.read().split(") ", 1)[1][0] != "Z"
    except (OSError, IndexError):
        return True


@dataclass
class JobStatus:
    """A job's state on disk (status.json): kind, state, progress, history, result or error."""

    job_id: str
    folder: Path
    kind: str
    state: str
    name: str = ""
    created: str = ""
    updated: str = ""
    pid: int | None = None
    pid_identity: str | None = None
    """:func:`process_identity` of ``pid`` (a status written before it was recorded has None)."""
    progress: float = 0.0
    message: str = ""
    history: list[dict[str, Any]] = field(default_factory=list)
    result: dict[str, Any] | None = None
    error: str | None = None

    @property
    def finished(self) -> bool:
        return self.state in FINISHED_STATES

    def running_for_s(self, now: datetime | None = None) -> float | None:
        """Seconds since the job was created (None without a readable creation time): an ablation
        whose runs report only when they end shows its bar empty for a run's length, and the
        panel says meanwhile how long it has been at it."""
        try:
            created = datetime.fromisoformat(self.created)
        except ValueError:
            return None
        return max(0.0, ((now or datetime.now(UTC)) - created).total_seconds())

    def to_dict(self) -> dict[str, Any]:
        data = dict(vars(self))
        data["folder"] = str(self.folder)
        return data

    @classmethod
    def read(cls, folder: Path) -> JobStatus:
        data = json.loads((folder / "status.json").read_text(encoding="utf-8"))
        data["folder"] = folder
        status = cls(**{key: data[key] for key in cls.__dataclass_fields__ if key in data})
        if not status.finished and not _job_alive(status.pid, status.pid_identity):
            # The worker is gone without a final word: it crashed or was killed.
            status.state = STATE_FAILED
            status.error = status.error or f"The worker stopped unexpectedly (see {folder / 'worker.log'})."
        return status

    def write(self) -> None:
        self.updated = _now()
        _write_json(self.folder / "status.json", self.to_dict())


class JobManager:
    """Starts, watches and cancels the jobs of one workspace."""

    def __init__(self, workspace: Workspace | Path | str) -> None:
        self.root = (workspace if isinstance(workspace, Workspace) else Workspace(Path(workspace))).jobs_dir
        self.root.mkdir(parents=True, exist_ok=True)

    def jobs(self) -> list[JobStatus]:
        """All jobs, newest first."""
        statuses = []
        for folder in self.root.iterdir():
            if (folder / "status.json").is_file():
                try:
                    statuses.append(JobStatus.read(folder))
                except (OSError, ValueError, TypeError):
                    continue
        return sorted(statuses, key=lambda status: status.created, reverse=True)

    def active(self) -> JobStatus | None:
        return next((job for job in self.jobs() if not job.finished), None)

    def get(self, job_id: str) -> JobStatus:
        folder = self.root / job_id
        if not (folder / "status.json").is_file():
            raise IntentError(f"No job {job_id!r} in {self.root}.")
        return JobStatus.read(folder)

    def start(self, kind: str, spec: JobSpec | dict[str, Any], name: str = "") -> JobStatus:
        """Start a job in a new worker process; JobBusyError while another one runs."""
        if not isinstance(spec, dict):
            if spec.kind != kind:
                raise ValueError(f"A {spec.kind} spec cannot start a {kind!r} job.")
            spec = spec.to_dict()
        if kind not in JOB_KINDS:
            raise ValueError(f"Unknown job kind {kind!r} (expected one of {', '.join(JOB_KINDS)}).")
        # The check and the creation happen under one exclusive lock: two sessions racing to start
        # a job cannot both find no active job.
        with _exclusive_lock(self.root / START_LOCK_FILE):
            running = self.active()
            if running is not None:
                raise JobBusyError(
                    f"Job {running.name or running.job_id} ({running.kind}) is still running: wait for it or cancel it first."
                )
            return self._launch(kind, spec, name)

    def _launch(self, kind: str, spec: dict[str, Any], name: str) -> JobStatus:
        job_id = datetime.now(UTC).strftime("%Y%m%d-%H%M%S-") + uuid.uuid4().hex[:6]
        folder = self.root / job_id
        folder.mkdir()
        _write_json(folder / "spec.json", {"kind": kind, **spec})
        status = JobStatus(job_id=job_id, folder=folder, kind=kind, state=STATE_QUEUED, name=name or job_id, created=_now())
        log = open(folder / "worker.log", "w")  # noqa: SIM115 - handed to the child
        process = subprocess.Popen(
            [sys.executable, "-m", "intent_core.jobs", str(folder)],
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # survives a restart of the app's server
        )
        log.close()
        status.pid, status.pid_identity = process.pid, process_identity(process.pid)
        status.write()
        return status

    def cancel(self, job_id: str) -> None:
        """Training stops after the current batch (the model so far is kept); an ablation's
        worker processes are stopped at once."""
        folder = self.root / job_id
        (folder / "cancel").touch()
        status = JobStatus.read(folder)
        if status.kind == "ablate" and not status.finished and status.pid is not None and _job_alive(status.pid, status.pid_identity):
            import signal

            os.killpg(status.pid, signal.SIGTERM)
            status.state, status.message = STATE_CANCELLED, "cancelled"
            status.write()


# ------------------------------------------------------------------------------------------
# The worker side


def _train(spec: TrainJobSpec, status: JobStatus, cancelled: Callable[[], bool]) -> dict[str, Any]:
    from intent_core.experiments import DataSpec, train_and_evaluate

    data = DataSpec(
        Path(spec.data_dir), [Path(p) for p in spec.roadmaps], [Path(p) for p in spec.labels_csvs], spec.workspace, spec.dataset,
        spec.label_source,
    )  # fmt: skip
    epochs = spec.settings.training.epochs
    last_write = [0.0]

    def on_epoch(record: Any, total: int) -> bool:
        status.history.append(vars(record))
        status.progress = record.epoch / total
        status.message = f"epoch {record.epoch}/{total}"
        status.write()
        return not cancelled()

    def on_batch(epoch: int, batch: int, batches: int) -> None:
        if time.monotonic() - last_write[0] > 1.0:
            last_write[0] = time.monotonic()
            status.progress = ((epoch - 1) + batch / batches) / epochs
            status.message = f"epoch {epoch}/{epochs}, batch {batch}/{batches}"
            status.write()

    status.message = "labelling and cutting windows"
    status.write()
    result = train_and_evaluate(
        data, spec.train_ids, spec.test_ids, spec.settings, out_dir=Path(spec.out_dir), on_epoch=on_epoch, on_batch=on_batch,
        preset=spec.preset,
    )  # fmt: skip
    test = result.metrics["test"]
    return {"model_dir": spec.out_dir, "test_accuracy": test["accuracy"], "test_macro_f1": test["macro_f1"], "cancelled": result.cancelled}


def _ablate(spec: AblationJobSpec, status: JobStatus, cancelled: Callable[[], bool]) -> dict[str, Any]:
    from intent_core.engine import Progress

    started = time.perf_counter()
    failed, finished_runs = [0], [0]
    writing = threading.Lock()  # the runs' reports and the heartbeat write the one status file

    def done(row: dict[str, Any], finished: int, total: int) -> None:
        with writing:
            failed[0] += bool(row.get("error"))
            finished_runs[0] = finished
            status.history.append(row)
            status.progress = max(status.progress, finished / total)
            status.message = (
                f"runs: {Progress(finished, total, time.perf_counter() - started, failed[0]).describe()} ({spec.engine} engine)"
            )
            status.write()

    stopped = threading.Event()

    def heartbeat() -> None:
        """The epochs of the runs under way count too: the bar moves before the first run ends."""
        from intent_core.experiments.ablation import sweep_progress

        while not stopped.wait(HEARTBEAT_S):
            share = sweep_progress(spec.out_dir, finished_runs[0])
            with writing:
                if share is not None and share > status.progress:
                    status.progress = share
                    status.write()

    beat = threading.Thread(target=heartbeat, name="ablation-progress", daemon=True)
    beat.start()
    try:
        return _run_sweep(spec, done)
    finally:
        stopped.set()
        beat.join(timeout=5)


def _run_sweep(spec: AblationJobSpec, done: Callable[[dict[str, Any], int, int], None]) -> dict[str, Any]:
    """The sweep ``spec`` names (the paper's variants or leave one location out), each run to ``done``."""
    from intent_core.experiments.ablation import run_ablation

    if spec.split == SPLIT_LOCATION:
        from intent_core.experiments.ablation import data_of
        from intent_core.experiments.locations import DEFAULT_PRESETS, run_location_split

        run_location_split(
            data_of(spec), [*spec.train_ids, *spec.test_ids], Path(spec.out_dir), presets=spec.presets or DEFAULT_PRESETS, seeds=spec.seeds,
            epochs=spec.epochs, jobs=spec.jobs, on_done=done,
        )  # fmt: skip
    else:
        run_ablation(spec, on_done=done)
    return {"results_dir": spec.out_dir}


def run_job(folder: Path) -> int:
    """Run the job in ``folder`` (the worker's entry point); the status file tells the outcome.

    The worker runs beside the app that started it: at a lower priority, leaving it one core."""
    run_in_background()
    configure_torch(leave_one_core=True)
    status = JobStatus.read(folder)
    spec = json.loads((folder / "spec.json").read_text(encoding="utf-8"))
    status.state, status.pid, status.pid_identity = STATE_RUNNING, os.getpid(), process_identity(os.getpid())
    status.write()

    def cancelled() -> bool:
        return (folder / "cancel").exists()

    try:
        typed = job_spec_from_dict(spec)
        result = _train(typed, status, cancelled) if isinstance(typed, TrainJobSpec) else _ablate(typed, status, cancelled)
    except IntentError as error:
        status.state, status.error = STATE_FAILED, str(error)
    except Exception as error:
        traceback.print_exc()
        status.state, status.error = STATE_FAILED, f"Unexpected {type(error).__name__}: {error} (details in {folder / 'worker.log'})."
    else:
        status.result = result
        # A training's result says whether it stopped early; a Cancel after its last epoch came
        # too late to stop anything, and the model it saved is kept and said so.
        stopped = result["cancelled"] if "cancelled" in result else cancelled()
        late = not stopped and cancelled()
        status.state = STATE_CANCELLED if stopped else STATE_DONE
        status.progress = 1.0 if status.state == STATE_DONE else status.progress
        status.message = (
            "cancelled" if stopped else "finished: the cancel came after the last epoch, the model is kept" if late else "finished"
        )
    status.write()
    return 0 if status.state == STATE_DONE else 1


if __name__ == "__main__":
    sys.exit(run_job(Path(sys.argv[1])))
