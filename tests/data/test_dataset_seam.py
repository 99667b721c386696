"""The dataset seam: a new adapter is one module plus one registration, and then label, train
and the app work on its folders. The fake adapter lives in tests/fakes/toy_adapter.py."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from intent_core.cli import main
from intent_core.data import ADAPTERS, AgentType, detect_dataset, load_recording, register_adapter
from intent_core.labelling import label_recording, read_labels_csv
from intent_core.roadmap import Roadmap, roadmap_filename
from tests.fakes.app_pages import player_data
from tests.fakes.toy_adapter import ToyAdapter, write_toy_folder


@pytest.fixture()
def toy_dir(small_dataset_dir: Path, tmp_path: Path):
    """Recordings 07 and 08 of the small dataset in the toy format, with their roadmaps, and the
    toy adapter registered for the test only."""
    recordings = [load_recording(small_dataset_dir, key, use_cache=False) for key in (7, 8)]
    folder = write_toy_folder(recordings, tmp_path / "toy")
    for location in (101, 102):
        shutil.copy(small_dataset_dir / roadmap_filename(location), folder / roadmap_filename(location))
    register_adapter(ToyAdapter())
    yield folder
    ADAPTERS.pop(ToyAdapter.name, None)


def test_the_folder_is_detected_and_the_classes_map_to_agent_types(toy_dir: Path, small_dataset_dir: Path) -> None:
    assert detect_dataset(toy_dir) == "toy" and detect_dataset(small_dataset_dir) == "ind"
    toy = load_recording(toy_dir, 7)
    original = load_recording(small_dataset_dir, 7, use_cache=False)
    assert toy.dataset == "toy" and original.dataset == "ind"
    assert set(toy.tracks_meta["class"]) <= {"Auto", "Lorry", "Walker", "Rider"}
    by_track = original.tracks_meta.set_index("trackId")["class"]
    assert (toy.tracks_meta.set_index("trackId")["agentType"] == by_track).all()  # the same agents, the same canonical types
    assert AgentType.PEDESTRIAN.value in set(toy.tracks_meta["agentType"])


def test_label_gives_the_same_labels_as_the_same_data_in_ind_format(toy_dir: Path, small_dataset_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "toy_labels.csv"
    assert main(["label", "--data", str(toy_dir), "--recording", "7", "--out", str(out)]) == 0
    toy_labels = read_labels_csv(out).set_index("trackId")
    original = load_recording(small_dataset_dir, 7, use_cache=False)
    expected = label_recording(original, Roadmap.load(small_dataset_dir / roadmap_filename(101))).labels.set_index("trackId")
    assert toy_labels["maneuver"].to_dict() == expected["maneuver"].to_dict()
    assert toy_labels["excluded"].to_dict() == expected["excluded"].to_dict()  # VFA through the agent types, not the toy's names
    assert (toy_labels["excluded"] == "pedestrian").sum() == (expected["excluded"] == "pedestrian").sum() > 0


@pytest.mark.slow
def test_train_records_the_dataset(toy_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "toy-model"
    code = main([
        "train", "--data", str(toy_dir), "--dataset", "toy", "--train", "7", "--test", "8", "--out", str(out),
        "--epochs", "1", "--layers", "1", "--units", "8",
    ])  # fmt: skip
    assert code == 0
    assert json.loads((out / "config.json").read_text())["data"]["dataset"] == "toy"


def test_the_app_plays_a_toy_recording(toy_dir: Path) -> None:
    from streamlit.testing.v1 import AppTest

    from intent_core.workspace import REPO_ROOT

    app = AppTest.from_file(str(REPO_ROOT / "studio.py"), default_timeout=120)
    app.session_state["_kept_data_dir"] = str(toy_dir)
    app.run()
    assert not app.exception
    recording = load_recording(toy_dir, 7)
    data = player_data(app)
    assert data["numFrames"] == recording.num_frames and data["frameRate"] == recording.meta.frame_rate_hz
    assert data["window"]["track"], "the toy recording's agents reach the browser player"
    assert app.sidebar.selectbox(key="dataset").value == "detect"


def test_the_toy_format_gets_the_cache_and_the_schema_check_for_free(toy_dir: Path, tmp_path: Path) -> None:
    from intent_core.data import find_recording, get_adapter, load_source
    from intent_core.errors import DataFormatError
    from intent_core.workspace import Workspace

    adapter = get_adapter("toy")
    assert isinstance(adapter, ToyAdapter)
    workspace = Workspace(tmp_path / "ws")
    source = find_recording(toy_dir, 7)
    first = load_source(source, workspace)
    again = load_source(source, workspace)
    assert adapter.parses == 1, "the second load is the parse cache's"
    pd.testing.assert_frame_equal(again.tracks, first.tracks)
    assert first.tracks["heading"].dtype == np.float32 and first.tracks["frame"].dtype == np.int64  # the canonical types
    assert "agentType" in again.tracks_meta
    # A broken scene file is the shared reader's one sentence, naming the line.
    scene = toy_dir / "scene_08.csv"
    lines = scene.read_text().splitlines()
    cells = lines[3].split(",")
    lines[3] = ",".join([*cells[:3], "north", *cells[4:]])
    scene.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match=r"^scene_08\.csv, column 'x', line 4: expected a number, found 'north'$"):
        load_source(find_recording(toy_dir, 8), workspace)
