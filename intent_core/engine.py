"""Where embarrassingly parallel work runs: here (``local``) or on Ray (``ray``).

``ray`` with no address starts Ray's own local instance in this process (nothing to install or
start beside ``pip install``); with an address (or ``RAY_ADDRESS``) it joins a running cluster.
Work is a list of items and one module-level function; each item becomes one Ray task with the
CPUs (and GPUs) it asks for. A task that raises, or whose worker dies, is retried once and then
reported as failed, so one bad run never hangs or sinks a sweep. Results come back to the driver
as they finish, in completion order.

Ray is imported only here and only when the engine is used: the CLI's start-up stays light.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, Generic, TypeVar

from intent_core.errors import IntentError

ENGINE_LOCAL: Final[str] = "local"
ENGINE_RAY: Final[str] = "ray"
ENGINES: Final[tuple[str, ...]] = (ENGINE_LOCAL, ENGINE_RAY)
RAY_ADDRESS_ENV_VAR: Final[str] = "RAY_ADDRESS"
RAY_DEFAULT_PORT: Final[int] = 6379
RAY_CLIENT_SCHEME: Final[str] = "ray://"
RAY_CLIENT_DEFAULT_PORT: Final[int] = 10001
RAY_CURRENT_CLUSTER_FILE: Final[Path] = Path("/tmp/ray/ray_current_cluster")
CONNECT_TIMEOUT_S: Final[float] = 30.0
TASK_RETRIES: Final[int] = 1
"""A task that raises or whose worker dies runs once more, then counts as failed."""

ItemT = TypeVar("ItemT")
ResultT = TypeVar("ResultT")


class EngineError(IntentError):
    """The engine cannot run the work (Ray missing, a cluster out of reach)."""


@dataclass(frozen=True)
class EngineConfig:
    """Which engine runs the work, and where: ``address`` only for ``ray`` (None: a local Ray
    instance, or the cluster ``RAY_ADDRESS`` names). ``ship_data`` sends the recordings through
    Ray's object store instead of reading them from a folder every node sees."""

    name: str = ENGINE_LOCAL
    address: str | None = None
    ship_data: bool = False

    def __post_init__(self) -> None:
        if self.name not in ENGINES:
            raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {self.name!r}")
        if self.name == ENGINE_LOCAL and (self.address or self.ship_data):
            given = "--address" if self.address else "--ship-data"
            raise ValueError(f"{given} needs --engine ray (the local engine runs here and reads the data folder), got engine {self.name!r}")

    @property
    def is_ray(self) -> bool:
        """Whether Ray runs the work."""
        return self.name == ENGINE_RAY

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (a job's spec)."""
        return {"engine": self.name, "address": self.address, "ship_data": self.ship_data}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EngineConfig:
        """Inverse of :meth:`to_dict`; missing keys take the defaults (the local engine)."""
        return cls(str(data.get("engine") or ENGINE_LOCAL), data.get("address") or None, bool(data.get("ship_data", False)))


@dataclass(frozen=True)
class TaskResources:
    """What one task needs of a node."""

    num_cpus: float = 1.0
    num_gpus: float = 0.0


@dataclass
class TaskOutcome(Generic[ItemT, ResultT]):
    """One item's end: its result, or the one-sentence reason it failed (after its retry)."""

    index: int
    item: ItemT
    result: ResultT | None = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        """Whether the task returned a result."""
        return self.error is None


@dataclass
class Progress:
    """Completed and total tasks, and the estimated time left from the mean time per task so far."""

    done: int
    total: int
    elapsed_s: float
    failed: int = 0

    @property
    def eta_s(self) -> float | None:
        """Seconds left, or None before anything finished."""
        if self.done == 0:
            return None
        return self.elapsed_s / self.done * (self.total - self.done)

    def describe(self) -> str:
        """``3/10 runs done, 1 failed, about 4 min left``."""
        failed = f", {self.failed} failed" if self.failed else ""
        eta = self.eta_s
        left = "" if eta is None or self.done == self.total else f", about {format_duration(eta)} left"
        return f"{self.done}/{self.total} done{failed}{left}"


def format_duration(seconds: float) -> str:
    """``45 s``, ``4 min``, ``2 h 05 min``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    minutes = round(seconds / 60)
    return f"{minutes} min" if minutes < 120 else f"{minutes // 60} h {minutes % 60:02d} min"


def resolve_address(address: str | None) -> str | None:
    """The cluster to join: ``address``, else ``RAY_ADDRESS``, else None (a local Ray instance).
    ``auto`` is the cluster ``ray start`` last started on this machine."""
    chosen = address or os.environ.get(RAY_ADDRESS_ENV_VAR) or None
    if chosen != "auto":
        return chosen
    try:
        return RAY_CURRENT_CLUSTER_FILE.read_text(encoding="utf-8").strip() or None
    except OSError:
        raise EngineError(
            "--address auto found no Ray cluster started on this machine "
            f"(no {RAY_CURRENT_CLUSTER_FILE}): run `ray start --head` first, or give the head's HOST:PORT."
        ) from None


def _host_and_port(address: str) -> tuple[str, int]:
    text, default_port = address, RAY_DEFAULT_PORT
    if text.startswith(RAY_CLIENT_SCHEME):
        text, default_port = text[len(RAY_CLIENT_SCHEME) :], RAY_CLIENT_DEFAULT_PORT
    host, _, port = text.rpartition(":") if ":" in text else (text, "", "")
    try:
        return host or "localhost", int(port) if port else default_port
    except ValueError:
        raise EngineError(f"Ray address {address!r} is not HOST:PORT (e.g. 10.0.0.5:6379 or ray://10.0.0.5:10001).") from None


def check_reachable(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """One sentence unless something listens at ``address`` (Ray itself would retry for minutes)."""
    host, port = _host_and_port(address)
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as error:
        reason = f"no answer within {timeout_s:g} s" if isinstance(error, TimeoutError) else (error.strerror or type(error).__name__)
        raise EngineError(
            f"Cannot reach the Ray cluster at {address} ({reason.lower()}): is `ray start --head` running there, and is the port open?"
        ) from None


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise EngineError("--engine ray needs the ray package: pip install -r requirements.txt.") from None
    return ray


@contextmanager
def ray_session(address: str | None = None, *, num_cpus: int | None = None, timeout_s: float = CONNECT_TIMEOUT_S) -> Iterator[Any]:
    """Ray, started locally (``address`` None) or joined to a cluster, shut down after unless a
    session was already open in this process (then it is used as it is)."""
    ray = _import_ray()
    if ray.is_initialized():
        yield ray
        return
    resolved = resolve_address(address)
    if resolved is not None:
        check_reachable(resolved, timeout_s)
    options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    if resolved is None:
        options["num_cpus"] = num_cpus
    else:
        options["address"] = resolved
        # Tasks on other nodes import intent_core from the driver's copy: the code travels too.
        import intent_core

        options["runtime_env"] = {"py_modules": [str(Path(intent_core.__file__).parent)]}
    try:
        # In the main thread: Ray sets its signal handlers there (elsewhere it exits the process).
        ray.init(**options)
    except Exception as error:
        raise EngineError(f"Ray could not start at {resolved or 'a local instance'}: {str(error).strip().splitlines()[0]}") from None
    try:
        yield ray
    finally:
        ray.shutdown()


def cluster_summary(ray: Any) -> dict[str, Any]:
    """The connected cluster's nodes and total CPUs, GPUs and memory (GiB)."""
    resources = ray.cluster_resources()
    nodes = [node for node in ray.nodes() if node.get("Alive")]
    return {
        "nodes": len(nodes),
        "cpus": float(resources.get("CPU", 0.0)),
        "gpus": float(resources.get("GPU", 0.0)),
        "memory_gib": round(float(resources.get("memory", 0.0)) / 2**30, 1),
    }


def pack_files(paths: Iterable[Path | str], root: Path | str) -> dict[str, bytes]:
    """The files among ``paths`` as bytes, keyed by their path relative to ``root`` (for a task on
    a node that does not see ``root``); missing paths are left out."""
    root = Path(root)
    return {Path(path).relative_to(root).as_posix(): Path(path).read_bytes() for path in paths if Path(path).is_file()}


def unpack_files(files: dict[str, bytes], into: Path) -> list[Path]:
    """Write :func:`pack_files`' output under ``into``; the paths written, in its order."""
    written = []
    for name, content in files.items():
        path = into / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content)
        written.append(path)
    return written


def require_visible_folder(folder: Path | str) -> None:
    """One sentence if this node does not see ``folder`` (the driver's data folder, not shipped)."""
    if not Path(folder).is_dir():
        raise IntentError(
            f"The recordings folder {folder} is not visible on node {socket.gethostname()}: "
            "put it on a folder every node mounts at the same path, or pass --ship-data."
        )


def describe_cluster(address: str | None, timeout_s: float = CONNECT_TIMEOUT_S) -> dict[str, Any]:
    """:func:`cluster_summary` of the cluster at ``address`` (None: a local Ray instance), asked
    from a child process: Ray wants to start in a main thread, which a page's script is not."""
    import json
    import subprocess
    import sys

    command = [sys.executable, "-m", "intent_core", "cluster", "--json", *(["--address", address] if address else [])]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=2 * timeout_s + 60, check=False)
    except subprocess.TimeoutExpired:
        raise EngineError(f"Ray did not answer within {2 * timeout_s + 60:g} s (address {address or 'local'}).") from None
    if done.returncode != 0:
        lines = [line for line in done.stderr.splitlines() if line.startswith("error: ")]
        raise EngineError(lines[-1].removeprefix("error: ") if lines else f"Asking Ray failed (exit status {done.returncode}).")
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def _failure_sentence(ray: Any, error: BaseException) -> str:
    """The task's own error as one line; a lost worker or node said as such."""
    exceptions = ray.exceptions
    if isinstance(error, exceptions.RayTaskError):
        cause = error.cause if getattr(error, "cause", None) is not None else error
        text = str(cause).strip().splitlines()
        return f"{type(cause).__name__}: {text[-1] if text else ''}".rstrip(": ")
    if isinstance(error, exceptions.TaskCancelledError):
        return "cancelled"
    if isinstance(error, exceptions.WorkerCrashedError | exceptions.NodeDiedError | exceptions.ObjectLostError):
        return f"its worker was lost twice ({type(error).__name__})"
    return f"{type(error).__name__}: {str(error).strip().splitlines()[0] if str(error).strip() else ''}"


@dataclass
class RayRun(Generic[ItemT, ResultT]):
    """Items run as Ray tasks of ``function`` (a module-level function, so workers import it),
    each given ``shared`` (put once into the object store) after its item."""

    function: Callable[..., ResultT]
    items: Sequence[ItemT]
    resources: TaskResources = field(default_factory=TaskResources)
    shared: Any = None

    def run(
        self, ray: Any, on_result: Callable[[TaskOutcome[ItemT, ResultT], Progress], None] | None = None
    ) -> list[TaskOutcome[ItemT, ResultT]]:
        """Every item's outcome, in completion order; ``on_result`` sees each as it comes.

        Ctrl+C cancels what is still running (force: the workers stop now) and re-raises."""
        remote = ray.remote(self.function).options(
            num_cpus=self.resources.num_cpus, num_gpus=self.resources.num_gpus, max_retries=TASK_RETRIES, retry_exceptions=True
        )
        shared_ref = ray.put(self.shared)
        started = time.perf_counter()
        pending = {remote.remote(item, shared_ref): index for index, item in enumerate(self.items)}
        outcomes: list[TaskOutcome[ItemT, ResultT]] = []
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    index = pending.pop(ref)
                    outcome: TaskOutcome[ItemT, ResultT] = TaskOutcome(index, self.items[index])
                    try:
                        outcome.result = ray.get(ref)
                    except Exception as error:
                        outcome.error = _failure_sentence(ray, error)
                    outcomes.append(outcome)
                    if on_result is not None:
                        failed = sum(not o.ok for o in outcomes)
                        on_result(outcome, Progress(len(outcomes), len(self.items), time.perf_counter() - started, failed))
        except KeyboardInterrupt:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
        return outcomes


__all__ = [
    "CONNECT_TIMEOUT_S",
    "ENGINES",
    "ENGINE_LOCAL",
    "ENGINE_RAY",
    "EngineConfig",
    "EngineError",
    "Progress",
    "RayRun",
    "TaskOutcome",
    "TaskResources",
    "check_reachable",
    "cluster_summary",
    "describe_cluster",
    "format_duration",
    "pack_files",
    "ray_session",
    "require_visible_folder",
    "resolve_address",
    "unpack_files",
]
