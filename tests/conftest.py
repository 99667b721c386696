"""Shared fixtures: the bundled sample and small generated recordings written to temp folders."""

from __future__ import annotations

import io
import os
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

import coverage.exceptions
import pytest

from intent_core.roadmap import roadmap_filename
from intent_core.sample import generate_recording, write_recording
from intent_core.sample.geometry import CROSSING_101, T_JUNCTION_102
from intent_core.sample.render import write_background
from intent_core.workspace import SAMPLE_DATA_DIR

# The suite always shares its cores (workers, app servers, browsers, CLI subprocesses): OpenMP
# threads that wait by spinning starve each other there, so they wait passively, in this process
# and the processes it starts (read when torch or scikit-learn loads OpenMP, after this line).
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
# The README installs with `pip install --no-compile`, so bytecode is written as modules are first
# imported. Where the shell forbids writing it (PYTHONDONTWRITEBYTECODE, set in this workplace), every
# process the suite starts (a CLI run, an app server, a sweep's worker) compiled torch, pandas and
# Streamlit from source again: 14-19 s an import against 6 s, measured from a clean clone.
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
sys.dont_write_bytecode = False

SMALL_DURATION_S = 30.0


@pytest.fixture(scope="session")
def sample_dir() -> Path:
    return SAMPLE_DATA_DIR


@pytest.fixture(scope="session")
def small_dataset_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two short generated recordings (07 at the crossing, 08 at the T-junction), with roadmaps."""
    folder = tmp_path_factory.mktemp("small_dataset")
    for key, location in (("07", CROSSING_101), ("08", T_JUNCTION_102)):
        recording = generate_recording(location, int(key), duration_s=SMALL_DURATION_S)
        write_recording(recording, folder, key)
        write_background(location, folder / f"{key}_background.png")
        location.roadmap().save(folder / roadmap_filename(location.location_id))
    return folder


INTERACTION_DURATION_S = 90.0


@pytest.fixture(scope="session")
def interaction_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A generated INTERACTION-format folder: 2 scenarios x 2 recordings of 90 s, maps, roadmaps, truth."""
    from intent_core.sample.formats import generate_interaction_sample

    folder = tmp_path_factory.mktemp("interaction")
    generate_interaction_sample(folder, duration_s=INTERACTION_DURATION_S, recordings_per_location=2)
    return folder


def _levelx_fake(tmp_path_factory: pytest.TempPathFactory, dataset: str, folder_name: str) -> Path:
    from intent_core.data import get_adapter
    from intent_core.sample import generate_sample
    from intent_core.sample.formats import relabel_as_levelx

    folder = tmp_path_factory.mktemp(dataset) / folder_name / "data"
    generate_sample(folder, duration_s=SMALL_DURATION_S, recordings_per_location=1)
    relabel_as_levelx(folder, dataset, get_adapter(dataset).background_scale_down)
    return folder


@pytest.fixture(scope="session")
def round_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fake rounD download (``rounD-dataset-v1.0/data``): two 30 s recordings with rounD's classes."""
    return _levelx_fake(tmp_path_factory, "round", "rounD-dataset-v1.0")


@pytest.fixture(scope="session")
def unid_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fake uniD download (``uniD-dataset-v1.0/data``): two 30 s recordings with uniD's classes."""
    return _levelx_fake(tmp_path_factory, "unid", "uniD-dataset-v1.0")


@pytest.fixture(scope="session")
def tiny_model_dir(small_dataset_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny model (tests/fakes/tiny_model.py), trained once for the session: copy it before changing it."""
    from tests.fakes.tiny_model import train_tiny_model

    return train_tiny_model(small_dataset_dir, tmp_path_factory.mktemp("tiny_model") / "tiny")


@pytest.fixture()
def recording_copy(small_dataset_dir: Path, tmp_path: Path) -> Path:
    """A private copy of recording 07 that a test may corrupt."""
    folder = tmp_path / "copy"
    folder.mkdir()
    for path in small_dataset_dir.glob("07_*"):
        shutil.copy(path, folder / path.name)
    return folder


@pytest.fixture()
def workspace(tmp_path: Path) -> Path:
    folder = tmp_path / "workspace"
    folder.mkdir()
    return folder


# The suite runs on pytest-xdist (the README's test command: `-n auto`). Workers share the cores,
# so each worker's torch gets its share of them: two 2-thread torches on two cores starve each other
# (issue 31 measured relu training at 16 windows/s so), and one thread each runs both at full speed.
XDIST_MAX_WORKERS: Final[int] = 4
"""At most this many workers for `-n auto`: each runs its own app server and browser when its
browser tests come, and the suite's long tests are few."""


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    from intent_core.threads import usable_cores

    return min(usable_cores(), XDIST_MAX_WORKERS)


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The modules with the most long tests (marked slow or browser) first, each module's tests in
    their order: the workers then share the long ones early, and the short ones fill the end. Run
    in file order, a 40 s type check came last and one worker waited 36 s for the other."""
    long_tests: dict[Path, int] = {}
    for item in items:
        heavy = item.get_closest_marker("slow") is not None or item.get_closest_marker("browser") is not None
        long_tests[item.path] = long_tests.get(item.path, 0) + int(heavy)
    items.sort(key=lambda item: -long_tests[item.path])  # stable: each module keeps its order


@pytest.fixture(autouse=True, scope="session")
def _torch_threads_of_a_worker() -> None:
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    if workers > 1:
        import torch

        from intent_core.threads import usable_cores

        torch.set_num_threads(max(1, usable_cores() // workers))


@pytest.fixture(autouse=True, scope="session")
def _isolated_workspace(tmp_path_factory: pytest.TempPathFactory):
    """Tests never write into the developer's data/workspace."""
    previous = os.environ.get("INTENT_WORKSPACE")
    os.environ["INTENT_WORKSPACE"] = str(tmp_path_factory.mktemp("workspace"))
    yield
    if previous is None:
        os.environ.pop("INTENT_WORKSPACE", None)
    else:
        os.environ["INTENT_WORKSPACE"] = previous


# Coverage floors per layer (issue 18), checked when the whole suite ran: the README's test command.
# pytest-cov measures every run (pyproject's [tool.coverage] also follows the app's server and the
# CLI's subprocesses); a run of a few tests, or one that skipped the browser, only reports.
COVERAGE_FLOORS_PERCENT: Final[dict[str, tuple[list[str], float]]] = {
    "intent_core": (["intent_core/*"], 95.0),
    "ui and pages": (["ui/*", "pages/*"], 85.0),
}


@dataclass
class _CoverageVerdict:
    percent_by_layer: dict[str, float] = field(default_factory=dict)
    not_enforced_because: str = ""


_coverage_verdict = _CoverageVerdict()
_skipped_tests: list[str] = []


def _why_floors_do_not_apply(session: pytest.Session) -> str:
    """Why this run does not count for the floors ("" when it does)."""
    config = session.config
    if config.option.markexpr or config.option.keyword:
        return "tests were selected with -m or -k"
    if config.args_source != pytest.Config.ArgsSource.TESTPATHS:
        return "test paths were named"
    if session.testsfailed:
        return "tests failed"
    if _skipped_tests:
        return f"{len(_skipped_tests)} tests were skipped, e.g. {_skipped_tests[0]}"
    return ""


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.skipped:
        _skipped_tests.append(report.nodeid)


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtestloop(session: pytest.Session):
    # Outside pytest-cov's own wrapper: when this resumes, its data (subprocesses too) is combined.
    result = yield
    if hasattr(session.config, "workerinput"):
        return result  # an xdist worker holds a part of the data: the controller judges the whole
    controller = getattr(session.config.pluginmanager.getplugin("_cov"), "cov_controller", None)
    if controller is None or controller.cov is None:
        return result
    _coverage_verdict.not_enforced_because = _why_floors_do_not_apply(session)
    for layer, (include, floor_percent) in COVERAGE_FLOORS_PERCENT.items():
        try:
            percent = controller.cov.report(include=include, file=io.StringIO())
        except coverage.exceptions.NoDataError:
            percent = 0.0
        _coverage_verdict.percent_by_layer[layer] = percent
        if not _coverage_verdict.not_enforced_because and percent < floor_percent:
            session.testsfailed += 1
    return result


def pytest_terminal_summary(terminalreporter) -> None:
    if not _coverage_verdict.percent_by_layer:
        return
    terminalreporter.write_sep("=", "coverage per layer")
    enforced = not _coverage_verdict.not_enforced_because
    for layer, percent in _coverage_verdict.percent_by_layer.items():
        floor_percent = COVERAGE_FLOORS_PERCENT[layer][1]
        below = percent < floor_percent
        verdict = f"{'below' if below else 'at or above'} the floor of {floor_percent:.0f}%"
        terminalreporter.write_line(f"{layer}: {percent:.1f}% ({verdict})", red=below and enforced, green=not below)
    if not enforced:
        terminalreporter.write_line(f"Floors not enforced: {_coverage_verdict.not_enforced_because}.")


@pytest.fixture()
def clean_main(monkeypatch: pytest.MonkeyPatch) -> None:
    """A plain ``__main__`` for tests whose code spawns worker processes.

    A spawned worker first re-runs the parent's ``__main__`` file. An AppTest earlier in the
    session leaves app.py there (Streamlit runs a page as ``__main__``), and a worker running the
    app dies. The sweep's real parents (the CLI, the job worker) have their own ``__main__``."""
    import sys
    import types

    monkeypatch.setitem(sys.modules, "__main__", types.ModuleType("__main__"))
