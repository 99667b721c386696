"""The shared parse cache (#30): INTERACTION's recordings are cached as inD's are."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pandas as pd

from intent_core.data import cache as cache_module
from intent_core.data import find_recording, interaction
from intent_core.data.cache import cache_paths, folder_signature
from intent_core.workspace import Workspace

SCENARIO_FILE = "DR_SMP_Crossing/000"


def test_an_interaction_recording_is_read_back_from_the_cache_unparsed(interaction_dir: Path, tmp_path: Path, monkeypatch) -> None:
    from intent_core.data import load_source

    folder = tmp_path / "copy"
    shutil.copytree(interaction_dir, folder)
    workspace = Workspace(tmp_path / "ws")
    source = find_recording(folder, SCENARIO_FILE)
    first = load_source(source, workspace)
    tracks_file, meta_file, fingerprint_file = cache_paths(source, workspace.cache_dir)
    assert tracks_file.is_file() and meta_file.is_file() and fingerprint_file.is_file()
    assert "/" not in tracks_file.name, "the key's folder is flattened into the file name"

    def no_parse(*_args, **_kwargs):
        raise AssertionError("parsed again")

    monkeypatch.setattr(interaction, "parse_file", no_parse)
    again = load_source(source, workspace)
    pd.testing.assert_frame_equal(again.tracks, first.tracks)
    pd.testing.assert_frame_equal(again.tracks_meta, first.tracks_meta)
    assert again.meta.frame_rate_hz == first.meta.frame_rate_hz == 10.0 and again.meta.duration_s == first.meta.duration_s
    monkeypatch.undo()

    vehicles = source.files["vehicles"]
    os.utime(vehicles, ns=(vehicles.stat().st_atime_ns, vehicles.stat().st_mtime_ns + 1_000_000_000))
    monkeypatch.setattr(interaction, "parse_file", no_parse)
    try:
        load_source(source, workspace)
    except AssertionError as error:
        assert "parsed again" in str(error), "an edited file is parsed again"
    else:
        raise AssertionError("an edited file was read from the cache")


def test_a_damaged_entry_is_parsed_again_and_rewritten(interaction_dir: Path, tmp_path: Path) -> None:
    from intent_core.data import load_source

    workspace = Workspace(tmp_path / "ws")
    source = find_recording(interaction_dir, SCENARIO_FILE)
    first = load_source(source, workspace)
    tracks_file, _, _ = cache_paths(source, workspace.cache_dir)
    tracks_file.write_bytes(b"not arrow")
    pd.testing.assert_frame_equal(load_source(source, workspace).tracks, first.tracks)
    assert tracks_file.stat().st_size > 100, "rewritten"


def test_a_source_file_that_is_gone_misses_the_cache_and_its_parse_names_it(interaction_dir: Path, tmp_path: Path) -> None:
    from intent_core.data import load_source
    from intent_core.data.cache import file_stats
    from intent_core.errors import IntentError

    folder = tmp_path / "copy"
    shutil.copytree(interaction_dir, folder)
    workspace = Workspace(tmp_path / "ws")
    source = find_recording(folder, SCENARIO_FILE)
    load_source(source, workspace)
    vehicles = source.files["vehicles"]
    assert file_stats(source)["vehicles"] == [vehicles.stat().st_size, vehicles.stat().st_mtime_ns]
    vehicles.unlink()
    assert file_stats(source)["vehicles"] == [-1, -1]
    try:
        load_source(source, workspace)
    except IntentError as error:
        assert vehicles.name in str(error)
    else:
        raise AssertionError("a recording whose file is gone loaded from the cache")


def test_the_folder_signature_changes_when_a_recording_comes_goes_or_is_rewritten(tmp_path: Path) -> None:
    folder = tmp_path / "data"
    folder.mkdir()
    (folder / "01_tracks.csv").write_text("a\n")
    before = folder_signature(folder)
    assert folder_signature(folder) == before  # nothing changed: the same key
    assert {name for name, _, _ in before} == {"", "01_tracks.csv"}
    (folder / "02_tracks.csv").write_text("b\n")
    added = folder_signature(folder)
    assert added != before and "02_tracks.csv" in {name for name, _, _ in added}
    (folder / "01_tracks.csv").write_text("a longer file\n")  # rewritten in place: the folder's own time stays
    assert folder_signature(folder) != added
    rewritten = folder_signature(folder)
    (folder / "02_tracks.csv").unlink()
    assert "02_tracks.csv" not in {name for name, _, _ in folder_signature(folder)} and folder_signature(folder) != rewritten


def test_the_folder_signature_looks_two_subfolders_down_and_no_further(tmp_path: Path) -> None:
    scenario = tmp_path / "recorded_trackfiles" / "DR_USA"  # INTERACTION's layout
    scenario.mkdir(parents=True)
    before = folder_signature(tmp_path)
    (scenario / "vehicle_tracks_000.csv").write_text("x\n")
    inside = folder_signature(tmp_path)
    assert os.path.join("recorded_trackfiles", "DR_USA", "vehicle_tracks_000.csv") in {name for name, _, _ in inside}
    assert inside != before
    (scenario / "deeper" / "still").mkdir(parents=True)
    (scenario / "deeper" / "still" / "unlisted.csv").write_text("y\n")
    names = {name for name, _, _ in folder_signature(tmp_path)}
    assert os.path.join("recorded_trackfiles", "DR_USA", "deeper") in names  # its own time still counts
    assert not any("still" in name for name in names)


def test_a_missing_folder_has_a_signature_of_its_own_and_a_huge_one_stops_counting(tmp_path: Path, monkeypatch) -> None:
    assert folder_signature(tmp_path / "missing") == (("", -1, -1),)
    monkeypatch.setattr(cache_module, "FOLDER_SIGNATURE_MAX_ENTRIES", 5)
    for index in range(10):
        (tmp_path / f"{index:02d}_tracks.csv").write_text("z\n")
    assert len(folder_signature(tmp_path)) == 5
