"""The labels cached on disk by recording and roadmap content (#31)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pandas as pd
import pytest

from intent_core.data import find_recording, load_source
from intent_core.labelling import cache as labels_cache
from intent_core.labelling import label_recording
from intent_core.labelling.cache import label_recording_cached, labels_cache_path
from intent_core.roadmap import Roadmap, roadmap_filename
from intent_core.workspace import Workspace


@pytest.fixture
def opened(small_dataset_dir: Path, tmp_path: Path):
    folder = tmp_path / "data"
    shutil.copytree(small_dataset_dir, folder)
    source = find_recording(folder, 7)
    recording = load_source(source, Workspace(tmp_path / "ws"), use_cache=False)
    return source, recording, folder / roadmap_filename(recording.location_id)


def _same(result, fresh) -> None:
    pd.testing.assert_frame_equal(result.labels, fresh.labels)
    pd.testing.assert_series_equal(result.roads.road, fresh.roads.road)
    assert result.roads.unique_road.tolist() == fresh.roads.unique_road.tolist() and result.roads.road_ids == fresh.roads.road_ids
    pd.testing.assert_frame_equal(result.frames, fresh.frames)


def test_a_second_server_reads_the_labels_back_unchanged_without_labelling(opened, tmp_path: Path, monkeypatch) -> None:
    source, recording, roadmap_path = opened
    cache = tmp_path / "cache"
    fresh = label_recording(recording, Roadmap.load(roadmap_path))
    _same(label_recording_cached(recording, source, roadmap_path, cache), fresh)
    assert labels_cache_path(cache, source, roadmap_path).is_file()

    def refuse(*_args, **_kwargs):
        raise AssertionError("labelled again")

    monkeypatch.setattr(labels_cache, "label_recording", refuse)
    _same(label_recording_cached(recording, source, roadmap_path, cache), fresh)


def test_another_roadmap_or_changed_files_label_again(opened, tmp_path: Path) -> None:
    source, recording, roadmap_path = opened
    cache = tmp_path / "cache"
    first = labels_cache_path(cache, source, roadmap_path)
    label_recording_cached(recording, source, roadmap_path, cache)
    roadmap = json.loads(roadmap_path.read_text())
    roadmap["roads"] = roadmap["roads"][1:]  # one region fewer: other labels
    roadmap_path.write_text(json.dumps(roadmap))
    assert labels_cache_path(cache, source, roadmap_path) != first
    changed = label_recording_cached(recording, source, roadmap_path, cache)
    _same(changed, label_recording(recording, Roadmap.load(roadmap_path)))
    assert len(list(cache.rglob("*.arrow"))) == 2
    before_touch = labels_cache_path(cache, source, roadmap_path)
    tracks = source.files["tracks"]
    os.utime(tracks, ns=(tracks.stat().st_atime_ns, tracks.stat().st_mtime_ns + 1_000_000_000))
    assert labels_cache_path(cache, source, roadmap_path) != before_touch, "an edited tracks file is another recording"


def test_a_damaged_or_mismatched_entry_is_labelled_again_and_an_unwritable_cache_costs_nothing(opened, tmp_path: Path) -> None:
    source, recording, roadmap_path = opened
    cache = tmp_path / "cache"
    fresh = label_recording(recording, Roadmap.load(roadmap_path))
    label_recording_cached(recording, source, roadmap_path, cache)
    entry = labels_cache_path(cache, source, roadmap_path)
    entry.write_bytes(entry.read_bytes()[:200])
    _same(label_recording_cached(recording, source, roadmap_path, cache), fresh)
    assert entry.stat().st_size > 200, "rewritten"
    shorter = type(recording)(
        recording.meta, recording.tracks_meta, recording.tracks.iloc[:-5], dataset=recording.dataset, key=recording.key
    )
    assert len(label_recording_cached(shorter, source, roadmap_path, cache).roads.road) == len(shorter.tracks), (
        "an entry of other rows is not taken"
    )
    blocked = tmp_path / "blocked"
    blocked.write_text("a file where the cache folder would be")
    _same(label_recording_cached(recording, source, roadmap_path, blocked), fresh)
