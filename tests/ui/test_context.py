"""The shared loaders' head start: the server reads the first recording into the very caches the
pages read from."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import pytest

from intent_core.data import find_recordings
from intent_core.errors import IntentError
from intent_core.roadmap import find_roadmap_path
from intent_core.workspace import Workspace
from ui import context


def _clear_loaders() -> None:
    for loader in (context._folder_listing, context._load, context._labels, context._scene, context._map_background):
        loader.clear()


@pytest.fixture()
def fresh_loaders():
    _clear_loaders()
    yield
    _clear_loaders()


def _read_again(*_args, **_kwargs):
    raise AssertionError("read again: the head start left nothing in the page's cache")


def test_the_first_recording_is_in_the_pages_caches_after_the_head_start(
    small_dataset_dir: Path, workspace: Path, monkeypatch: pytest.MonkeyPatch, fresh_loaders, caplog
) -> None:
    monkeypatch.setenv("INTENT_WORKSPACE", str(workspace))
    with caplog.at_level(logging.WARNING):
        assert context.warm_first_recording(["--data", str(small_dataset_dir)]) is None
    assert "missing ScriptRunContext" not in caplog.text
    # What Playback's first run asks for, with every read behind the caches made to fail.
    for name in ("load_source", "label_recording_cached", "PlaybackScene", "map_background"):
        monkeypatch.setattr(context, name, _read_again)
    source = next(s for s in find_recordings(small_dataset_dir, None) if s.key == "07")  # the sidebar's default: the first
    ws = Workspace.resolve()
    recording = context.load_recording_cached(source, ws)
    assert recording.recording_id == 7
    roadmap_path = find_roadmap_path(recording.location_id, small_dataset_dir, ws, source.dataset)
    labels = context.labels_cached(source, recording, roadmap_path, ws)
    assert labels.recording is recording and len(labels.labels) == len(recording.tracks_meta)
    scene = context.scene_cached(source, recording, labels, roadmap_path)
    assert scene.recording is recording
    background = context.map_background_cached(recording, ws)
    assert background.uri is not None and background.uri.startswith("data:image/jpeg;base64,")
    # The second recording was not read ahead.
    other = next(s for s in find_recordings(small_dataset_dir, None) if s.key == "08")
    with pytest.raises(AssertionError, match="read again"):
        context.load_recording_cached(other, ws)


def test_a_folder_without_recordings_gives_a_reason_not_an_error(tmp_path: Path, workspace: Path, monkeypatch, fresh_loaders) -> None:
    monkeypatch.setenv("INTENT_WORKSPACE", str(workspace))
    empty = tmp_path / "empty"
    empty.mkdir()
    assert str(empty) in context.warm_first_recording(["--data", str(empty)])
    assert context.warm_first_recording(["--data", str(tmp_path / "missing")])  # a missing folder: its error, as a string


def test_a_broken_first_recording_is_left_to_the_page(recording_copy: Path, workspace: Path, monkeypatch, fresh_loaders) -> None:
    monkeypatch.setenv("INTENT_WORKSPACE", str(workspace))
    tracks = recording_copy / "07_tracks.csv"
    tracks.write_text(tracks.read_text().splitlines()[0].replace("xCenter", "xCentre") + "\n1,2,3\n")
    problem = context.warm_first_recording(["--data", str(recording_copy)])
    assert problem and "07_tracks.csv" in problem


def test_a_recording_copied_in_while_the_app_runs_is_listed_and_an_unchanged_folder_is_not_listed_again(
    recording_copy: Path, small_dataset_dir: Path, monkeypatch: pytest.MonkeyPatch, fresh_loaders
) -> None:
    listing = context.folder_listing(recording_copy, None)
    assert listing.detected == "ind" and [s.key for s in listing.sources] == ["07"]
    assert listing.recordings["key"].tolist() == ["07"] and listing.error is None
    listed = []
    real_find = context.find_recordings
    monkeypatch.setattr(context, "find_recordings", lambda *args: listed.append(args) or real_find(*args))
    for _ in range(3):
        assert context.recording_list(str(recording_copy), None)[0]["key"].tolist() == ["07"]
    assert listed == []  # the same folder: from the cache
    for path in small_dataset_dir.glob("08_*"):
        shutil.copy(path, recording_copy / path.name)
    recordings, problems = context.recording_list(str(recording_copy), None)
    assert recordings["key"].tolist() == ["07", "08"] and problems == [] and len(listed) == 1
    assert recordings.set_index("key").loc["08", "location"] == 102


def test_a_folder_that_gives_no_recordings_keeps_its_one_sentence(tmp_path: Path, fresh_loaders) -> None:
    missing = tmp_path / "nowhere"
    listing = context.folder_listing(missing, None)
    assert listing.detected is None and listing.sources == () and listing.error and str(missing) in listing.error
    with pytest.raises(IntentError, match="nowhere"):
        context.recording_list(str(missing), None)
