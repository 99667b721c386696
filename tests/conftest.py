"""Shared fixtures: the bundled sample and small generated recordings written to temp folders."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from intent_core.roadmap import roadmap_filename
from intent_core.sample import generate_recording, write_recording
from intent_core.sample.geometry import CROSSING_101, T_JUNCTION_102
from intent_core.sample.render import write_background
from intent_core.workspace import SAMPLE_DATA_DIR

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


@pytest.fixture(autouse=True, scope="session")
def _isolated_workspace(tmp_path_factory: pytest.TempPathFactory):
    """Tests never write into the developer's data/workspace."""
    import os

    previous = os.environ.get("INTENT_WORKSPACE")
    os.environ["INTENT_WORKSPACE"] = str(tmp_path_factory.mktemp("workspace"))
    yield
    if previous is None:
        os.environ.pop("INTENT_WORKSPACE", None)
    else:
        os.environ["INTENT_WORKSPACE"] = previous
