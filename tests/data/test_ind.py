"""The inD adapter: discovery, loading, caching, and one clear error per corruption."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.feather as pa_feather
import pytest

from intent_core.data import find_recordings, load_recording
from intent_core.data.schema import TRACKS_COLUMNS
from intent_core.errors import DataFormatError, DatasetFolderError
from intent_core.workspace import REPO_ROOT


def _rewrite(path: Path, transform) -> None:
    lines = path.read_text().splitlines()
    path.write_text("\n".join(transform(lines)) + "\n")


def _set_cell(path: Path, line: int, column: str, value: str) -> None:
    """Replace one cell; ``line`` counts the header as line 1."""

    def transform(lines: list[str]) -> list[str]:
        index = lines[0].split(",").index(column)
        cells = lines[line - 1].split(",")
        cells[index] = value
        lines[line - 1] = ",".join(cells)
        return lines

    _rewrite(path, transform)


def test_find_recordings_ignores_other_files(recording_copy: Path) -> None:
    (recording_copy / "notes.txt").write_text("not a recording")
    (recording_copy / "7_tracks.csv").write_text("one digit: not inD")
    sources = find_recordings(recording_copy)
    assert [source.key for source in sources] == ["07"]
    assert set(sources[0].files) == {"recordingMeta", "tracksMeta", "tracks", "background"}


def test_missing_or_empty_folder_gives_clear_error(tmp_path: Path) -> None:
    with pytest.raises(DatasetFolderError, match="does not exist"):
        find_recordings(tmp_path / "nowhere")
    with pytest.raises(DatasetFolderError, match="No inD recording"):
        find_recordings(tmp_path)


def test_a_downloads_top_folder_points_at_its_data_subfolder(small_dataset_dir: Path, tmp_path: Path) -> None:
    download = tmp_path / "inD-dataset-v1.0"
    (download / "data").mkdir(parents=True)
    (download / "maps").mkdir()
    for path in small_dataset_dir.glob("0[78]_*"):
        (download / "data" / path.name).symlink_to(path)
    with pytest.raises(DatasetFolderError) as raised:
        find_recordings(download)
    assert str(raised.value) == (
        f"No inD recording in {download}, but its subfolder data/ holds 2 recordings (where a download keeps them): "
        f"point the data folder at {download / 'data'}."
    )
    assert [source.key for source in find_recordings(download / "data")] == ["07", "08"]
    (download / "data" / "notes.txt").write_text("no recording")
    for path in (download / "data").glob("0*"):
        path.unlink()
    with pytest.raises(DatasetFolderError, match=r"^No inD recording in .*inD-dataset-v1.0 \(expected files named like"):
        find_recordings(download)  # an empty data/ is no hint


def test_load_round_trip_matches_csv(small_dataset_dir: Path) -> None:
    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    raw = pd.read_csv(small_dataset_dir / "07_tracks.csv")
    assert len(recording.tracks) == len(raw) > 1000
    assert list(recording.tracks.columns) == [spec.name for spec in TRACKS_COLUMNS]
    np.testing.assert_array_equal(recording.tracks["xCenter"].to_numpy(), raw["xCenter"].to_numpy())
    assert recording.tracks["trackId"].dtype == np.int64
    assert recording.meta.recording_id == 7
    assert recording.meta.location_id == 101
    assert recording.meta.frame_rate_hz == 25.0
    assert recording.num_frames == 750
    assert recording.duration_s == pytest.approx(30.0)
    assert set(recording.tracks_meta["trackId"]) == set(raw["trackId"])
    image = recording.background_image
    assert image is not None and image.ndim == 3 and image.shape[2] == 3


def test_tracks_keep_positions_in_float64_and_the_tracker_quantities_in_float32(recording_copy: Path) -> None:
    raw = pd.read_csv(recording_copy / "07_tracks.csv")
    tracks = load_recording(recording_copy, 7, use_cache=False).tracks
    single = {
        "heading",
        "width",
        "length",
        *(f"{axis}{kind}" for axis in ("x", "y", "lon", "lat") for kind in ("Velocity", "Acceleration")),
    }
    assert {name for name in tracks.columns if tracks[name].dtype == np.float32} == single
    assert tracks["xCenter"].dtype == tracks["yCenter"].dtype == np.float64
    np.testing.assert_array_equal(tracks["xCenter"].to_numpy(), raw["xCenter"].to_numpy())
    for name in single:  # each value is the float32 nearest the file's text
        np.testing.assert_array_equal(tracks[name].to_numpy(), raw[name].to_numpy().astype(np.float32), err_msg=name)


def test_cache_is_used_and_invalidated_when_source_changes(recording_copy: Path, workspace: Path) -> None:
    first = load_recording(recording_copy, 7, workspace=workspace)
    cached = list((workspace / "cache").rglob("*.arrow"))
    assert len(cached) == 2
    second = load_recording(recording_copy, 7, workspace=workspace)
    pd.testing.assert_frame_equal(first.tracks, second.tracks)
    pd.testing.assert_frame_equal(first.tracks_meta, second.tracks_meta)
    # The reload reads the cache, not the CSV: a cached value the CSV does not hold comes back.
    tracks_cache = next(path for path in cached if path.name.endswith("_tracks.arrow"))
    marked = first.tracks.assign(xCenter=first.tracks["xCenter"] + 1000.0)
    pa_feather.write_feather(pa.Table.from_pandas(marked, preserve_index=False), tracks_cache, compression="lz4")
    assert load_recording(recording_copy, 7, workspace=workspace).tracks["xCenter"].iloc[0] == first.tracks["xCenter"].iloc[0] + 1000.0

    tracks_path = recording_copy / "07_tracks.csv"
    _set_cell(tracks_path, 2, "xCenter", "12.345")
    stat = tracks_path.stat()
    os.utime(tracks_path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10_000_000))
    third = load_recording(recording_copy, 7, workspace=workspace)
    assert third.tracks["xCenter"].iloc[0] == 12.345
    assert first.tracks["xCenter"].iloc[0] != 12.345


def test_damaged_cache_is_rebuilt(recording_copy: Path, workspace: Path) -> None:
    reference = load_recording(recording_copy, 7, workspace=workspace)
    for cached in (workspace / "cache").rglob("*.arrow"):
        cached.write_bytes(b"garbage")
    again = load_recording(recording_copy, 7, workspace=workspace)
    pd.testing.assert_frame_equal(reference.tracks, again.tracks)


def test_extra_columns_other_order_and_crlf_are_accepted(recording_copy: Path) -> None:
    """A file written by another tool: shuffled columns, an extra column, CRLF, scientific notation."""
    tracks_path = recording_copy / "07_tracks.csv"
    original = pd.read_csv(tracks_path)
    shuffled = original[list(reversed(original.columns))].copy()
    shuffled["laneId"] = 3
    text = shuffled.to_csv(index=False, lineterminator="\r\n", float_format="%.6e")
    tracks_path.write_text(text)
    meta_path = recording_copy / "07_tracksMeta.csv"
    meta = pd.read_csv(meta_path)
    meta["extraInfo"] = "x"
    meta.to_csv(meta_path, index=False)

    recording = load_recording(recording_copy, 7, use_cache=False)
    assert list(recording.tracks.columns)[: len(TRACKS_COLUMNS)] == [spec.name for spec in TRACKS_COLUMNS]
    assert "laneId" in recording.tracks.columns
    np.testing.assert_allclose(recording.tracks["xCenter"].to_numpy(), original["xCenter"].to_numpy(), rtol=1e-6)
    assert "extraInfo" in recording.tracks_meta.columns


def test_unsorted_rows_are_sorted(recording_copy: Path) -> None:
    tracks_path = recording_copy / "07_tracks.csv"
    original = pd.read_csv(tracks_path)
    original.sample(frac=1.0, random_state=1).to_csv(tracks_path, index=False)
    recording = load_recording(recording_copy, 7, use_cache=False)
    tracks = recording.tracks
    assert tracks["trackId"].is_monotonic_increasing
    assert (tracks.groupby("trackId")["frame"].diff().dropna() == 1).all()


CORRUPTIONS = {
    "missing file": (
        lambda d: (d / "07_tracksMeta.csv").unlink(),
        ["07_tracksMeta.csv", "file not found"],
    ),
    "empty file": (
        lambda d: (d / "07_tracks.csv").write_text(""),
        ["07_tracks.csv", "empty"],
    ),
    "missing column": (
        lambda d: _rewrite(
            d / "07_tracks.csv", lambda lines: [",".join(c for i, c in enumerate(line.split(",")) if i != 5) for line in lines]
        ),
        ["07_tracks.csv", "missing column 'yCenter'"],
    ),
    "text in numeric column": (
        lambda d: _set_cell(d / "07_tracks.csv", 13, "xCenter", "abc"),
        ["07_tracks.csv", "column 'xCenter'", "line 13", "expected a number, found 'abc'"],
    ),
    "NaN in required column": (
        lambda d: _set_cell(d / "07_tracks.csv", 40, "heading", "NaN"),
        ["07_tracks.csv", "column 'heading'", "line 40", "expected a finite number"],
    ),
    "empty cell in required column": (
        lambda d: _set_cell(d / "07_tracks.csv", 41, "yVelocity", ""),
        ["07_tracks.csv", "column 'yVelocity'", "line 41", "expected a finite number"],
    ),
    "inf in required column": (
        lambda d: _set_cell(d / "07_tracks.csv", 7, "xVelocity", "inf"),
        ["07_tracks.csv", "column 'xVelocity'", "line 7", "found inf"],
    ),
    "duplicate trackId and frame": (
        lambda d: _rewrite(d / "07_tracks.csv", lambda lines: [*lines[:20], lines[5], *lines[20:]]),
        ["07_tracks.csv", "column 'frame'", "line 21", "twice"],
    ),
    "trackId missing from tracksMeta": (
        lambda d: _set_cell(d / "07_tracks.csv", 30, "trackId", "999"),
        ["07_tracks.csv", "column 'trackId'", "line 30", "trackId 999 is not listed in 07_tracksMeta.csv"],
    ),
    "recordingId differs between files": (
        lambda d: _set_cell(d / "07_tracksMeta.csv", 3, "recordingId", "8"),
        ["07_tracksMeta.csv", "column 'recordingId'", "line 3", "differs from recordingId 7 in 07_recordingMeta.csv"],
    ),
    "frameRate not positive": (
        lambda d: _set_cell(d / "07_recordingMeta.csv", 2, "frameRate", "0"),
        ["07_recordingMeta.csv", "column 'frameRate'", "expected a positive number"],
    ),
    "integer column with a fraction": (
        lambda d: _set_cell(d / "07_tracks.csv", 9, "frame", "8.5"),
        ["07_tracks.csv", "column 'frame'", "line 9", "expected an integer"],
    ),
    "ragged row": (
        lambda d: _rewrite(d / "07_tracks.csv", lambda lines: [*lines[:4], lines[4] + ",1", *lines[5:]]),
        ["07_tracks.csv", "not a readable CSV file"],
    ),
    "frame far beyond the recording": (
        lambda d: _set_cell(d / "07_tracks.csv", 3, "frame", "1000000000000"),
        ["07_tracks.csv", "column 'frame'", "line 3", "past the recording's end", "at most frame 775"],
    ),
    "tracksMeta row without track rows": (
        lambda d: _rewrite(d / "07_tracksMeta.csv", lambda lines: [*lines, "7,500,0,9,10,1.8,4.5,car"]),
        ["07_tracksMeta.csv", "trackId 500 has no rows in 07_tracks.csv"],
    ),
    "initialFrame disagrees with the rows": (
        lambda d: _set_cell(d / "07_tracksMeta.csv", 3, "initialFrame", "1"),
        ["07_tracksMeta.csv", "column 'numFrames'", "line 3", "expected finalFrame - initialFrame + 1"],
    ),
    "finalFrame and numFrames disagree with the rows": (
        lambda d: (_set_cell(d / "07_tracksMeta.csv", 2, "finalFrame", "95"), _set_cell(d / "07_tracksMeta.csv", 2, "numFrames", "96")),
        [
            "07_tracksMeta.csv",
            "column 'finalFrame'",
            "line 2",
            "trackId 0 has finalFrame 95, but its rows in 07_tracks.csv give {final_frame_0}",
        ],
    ),
    "header-only tracks file with listed tracks": (
        lambda d: _rewrite(d / "07_tracks.csv", lambda lines: lines[:1]),
        ["07_tracksMeta.csv", "has no rows in 07_tracks.csv"],
    ),
    "unknown class": (
        lambda d: _set_cell(d / "07_tracksMeta.csv", 4, "class", "tram"),
        ["07_tracksMeta.csv", "column 'class'", "line 4", "unknown class 'tram'", "car, truck_bus, pedestrian, bicycle"],
    ),
    "vehicle width not positive": (
        lambda d: _set_cell(d / "07_tracksMeta.csv", 2, "width", "0"),
        ["07_tracksMeta.csv", "column 'width'", "line 2", "expected a positive size"],
    ),
    "vehicle length not positive in a row": (
        lambda d: _set_cell(d / "07_tracks.csv", 5, "length", "-1"),
        ["07_tracks.csv", "column 'length'", "line 5", "expected a positive size"],
    ),
    "implausible orthoPxToMeter": (
        lambda d: _set_cell(d / "07_recordingMeta.csv", 2, "orthoPxToMeter", "250"),
        ["07_recordingMeta.csv", "column 'orthoPxToMeter'", "implausible 250.0 metres per pixel"],
    ),
    "implausible frameRate": (
        lambda d: _set_cell(d / "07_recordingMeta.csv", 2, "frameRate", "5000"),
        ["07_recordingMeta.csv", "column 'frameRate'", "implausible frame rate 5000.0"],
    ),
    "recordingId differs from the file name": (
        lambda d: [_set_cell(d / f"07_{kind}.csv", 2, "recordingId", "9") for kind in ("recordingMeta",)],
        ["07_recordingMeta.csv", "column 'recordingId'", "line 2", "recordingId 9 does not match the file name (expected 7)"],
    ),
    "bytes that are not UTF-8": (
        lambda d: (d / "07_tracks.csv").write_bytes(_replace_line(d / "07_tracks.csv", 17, b"7,\xff\xfe")),
        ["07_tracks.csv", "line 17", "not UTF-8"],
    ),
}


def _replace_line(path: Path, line: int, prefix: bytes) -> bytes:
    lines = path.read_bytes().split(b"\n")
    lines[line - 1] = prefix + lines[line - 1][len(prefix) :]
    return b"\n".join(lines)


@pytest.mark.parametrize("corruption", sorted(CORRUPTIONS))
def test_each_corruption_gives_one_clear_error(recording_copy: Path, corruption: str) -> None:
    corrupt, expected_parts = CORRUPTIONS[corruption]
    corrupt(recording_copy)
    with pytest.raises(DataFormatError) as caught:
        load_recording(recording_copy, 7, use_cache=False)
    message = str(caught.value)
    assert "\n" not in message
    for part in expected_parts:
        if "{final_frame_0}" in part:  # the last frame of track 0, read from the rows themselves
            tracks = pd.read_csv(recording_copy / "07_tracks.csv")
            part = part.format(final_frame_0=int(tracks.loc[tracks["trackId"] == 0, "frame"].max()))
        assert part in message, f"{part!r} not in {message!r}"


def _run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "intent_core", *args], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)


def test_cli_validate_passes_on_bundled_sample(sample_dir: Path) -> None:
    result = _run_cli("validate", str(sample_dir))
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 7
    assert lines[0].startswith("01  location 101  tracks ")
    assert "frames 3750  duration 150.0 s" in lines[0]
    assert "car " in lines[0] and "pedestrian " in lines[0]


@pytest.mark.parametrize("corruption", ["text in numeric column", "duplicate trackId and frame", "missing file", "frameRate not positive"])
def test_cli_validate_reports_corruption_without_traceback(recording_copy: Path, corruption: str) -> None:
    CORRUPTIONS[corruption][0](recording_copy)
    result = _run_cli("validate", str(recording_copy))
    assert result.returncode == 1
    assert "Traceback" not in result.stdout + result.stderr
    invalid_lines = [line for line in result.stdout.splitlines() if "INVALID" in line]
    assert len(invalid_lines) == 1
    for part in CORRUPTIONS[corruption][1]:
        assert part in invalid_lines[0]


def test_cli_validate_fills_and_uses_the_cache_and_sees_a_changed_file(recording_copy: Path, tmp_path: Path) -> None:
    workspace = tmp_path / "ws"
    result = _run_cli("validate", str(recording_copy), "--workspace", str(workspace), "--no-cache")
    assert result.returncode == 0 and not (workspace / "cache").exists()
    result = _run_cli("validate", str(recording_copy), "--workspace", str(workspace))
    assert result.returncode == 0 and len(list((workspace / "cache").rglob("07_*.arrow"))) == 2
    CORRUPTIONS["duplicate trackId and frame"][0](recording_copy)
    result = _run_cli("validate", str(recording_copy), "--workspace", str(workspace))
    assert result.returncode == 1 and "INVALID" in result.stdout, "a changed file is checked again, not taken from the cache"


def test_cli_validate_missing_folder(tmp_path: Path) -> None:
    result = _run_cli("validate", str(tmp_path / "absent"))
    assert result.returncode == 1
    assert result.stderr.strip().count("\n") == 0
    assert "does not exist" in result.stderr and "Traceback" not in result.stderr


def _png_claiming(width: int, height: int) -> bytes:
    """A PNG whose header (with a valid CRC) claims ``width`` x ``height`` pixels."""
    import struct
    import zlib

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    ihdr = struct.pack(">I", len(header)) + b"IHDR" + header + struct.pack(">I", zlib.crc32(b"IHDR" + header))
    end = struct.pack(">I", 0) + b"IEND" + struct.pack(">I", zlib.crc32(b"IEND"))
    return b"\x89PNG\r\n\x1a\n" + ihdr + end


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (b"", "the file is empty"),
        (b"GIF89a not a png at all", "not a PNG image"),
        (_png_claiming(100_000, 100_000), "more than the 64,000,000 pixels a background may have"),
        (_png_claiming(10_000, 10_000), "10000×10000 pixels, more than the 64,000,000 pixels"),
        (b"\x89PNG\r\n\x1a\n" + b"\x00" * 20, "not a readable PNG image"),
    ],
)
def test_a_broken_background_loads_without_it_and_says_why(recording_copy: Path, content: bytes, expected: str) -> None:
    (recording_copy / "07_background.png").write_bytes(content)
    recording = load_recording(recording_copy, 7, use_cache=False)
    assert recording.background_path is None and recording.background_image is None
    assert len(recording.warnings) == 1 and recording.warnings[0].startswith("07_background.png: ")
    assert expected in recording.warnings[0] and recording.warnings[0].endswith("the map is drawn without it.")
    result = _run_cli("validate", str(recording_copy))
    assert result.returncode == 0 and "07  WARNING  07_background.png" in result.stdout


def test_validate_names_a_non_utf8_line_and_goes_on(small_dataset_dir: Path, tmp_path: Path) -> None:
    folder = tmp_path / "two"
    folder.mkdir()
    for path in [*small_dataset_dir.glob("07_*"), *small_dataset_dir.glob("08_*")]:
        (folder / path.name).write_bytes(path.read_bytes())
    (folder / "07_tracksMeta.csv").write_bytes(_replace_line(folder / "07_tracksMeta.csv", 3, b"7,1,0,149,150,1.961,4.583,c\xe4r"))
    result = _run_cli("validate", str(folder))
    assert result.returncode == 1 and "Traceback" not in result.stdout + result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith("07  INVALID  07_tracksMeta.csv, line 3: bytes that are not UTF-8")
    assert lines[1].startswith("08  location 102")


def test_a_column_of_dates_is_one_sentence_naming_the_file_and_column(recording_copy: Path) -> None:
    import pandas as pd

    from intent_core.data import load_recording
    from intent_core.errors import DataFormatError

    path = recording_copy / "07_tracks.csv"
    tracks = pd.read_csv(path)
    tracks["xCenter"] = "2020-01-01"
    tracks.to_csv(path, index=False)
    with pytest.raises(DataFormatError) as error:
        load_recording(recording_copy, 7, use_cache=False)
    assert str(error.value) == "07_tracks.csv, column 'xCenter': expected numbers, found values of type date32[day]"
