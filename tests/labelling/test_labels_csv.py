"""The labels CSV: spreadsheet-safe cells that import restores exactly, and per-row consistency."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import pandas as pd
import pytest

from intent_core.errors import DataFormatError
from intent_core.labelling import LABEL_COLUMNS, read_labels_csv, write_labels_csv
from intent_core.labelling.labels_csv import SPREADSHEET_TRIGGERS, labels_csv_text, write_frames_csv

HOSTILE = ["=cmd|' /C calc'!A0", '=HYPERLINK("http://x","y")', "@SUM(1+1)", "+1", "-2", "\tlead tab", "\rlead cr", "'=already quoted"]


def _labels(notes: list[str]) -> pd.DataFrame:
    rows = [
        {
            "recordingId": 7, "trackId": index, "class": "car", "excluded": "", "entryRoad": "-N_in" if index == 0 else "N_in",
            "exitRoad": "E_out", "maneuver": "left", "eventFrame": 10 + index, "autoManeuver": "left", "autoEventFrame": 10 + index,
            "status": "corrected", "annotator": "@bob" if index == 1 else "ana", "updatedAt": "2026-05-01T12:00:00+00:00", "note": note,
        }
        for index, note in enumerate(notes)
    ]  # fmt: skip
    frame = pd.DataFrame(rows, columns=list(LABEL_COLUMNS))
    for column in ("eventFrame", "autoEventFrame"):
        frame[column] = frame[column].astype("Int64")
    return frame


def test_exported_cells_never_start_a_formula_and_import_restores_them(tmp_path: Path) -> None:
    labels = _labels([*HOSTILE, "plain, with a comma", "a = b"])
    path = tmp_path / "labels.csv"
    write_labels_csv(labels, path)
    cells = [cell for row in csv.reader(io.StringIO(path.read_bytes().decode(), newline="")) for cell in row]
    assert not [cell for cell in cells if cell[:1] in SPREADSHEET_TRIGGERS]
    by_note = dict(zip(labels["note"], pd.read_csv(path, dtype=str, keep_default_na=False)["note"], strict=True))
    assert by_note["=cmd|' /C calc'!A0"] == "'=cmd|' /C calc'!A0"
    assert by_note["'=already quoted"] == "''=already quoted", "a quote before a trigger is escaped too, so import is exact"
    assert by_note["a = b"] == "a = b"
    again = read_labels_csv(path)
    pd.testing.assert_frame_equal(again, labels, check_dtype=False)
    assert labels_csv_text(labels).encode() == path.read_bytes(), "the page's downloads and the CLI write the same bytes"


def test_per_frame_csv_escapes_road_labels(tmp_path: Path) -> None:
    frames = pd.DataFrame({"trackId": [1, 1, 2], "road": pd.Categorical(["=x", "N_in", "=x"]), "note": ["@a", "b", None]})
    path = tmp_path / "frames.csv"
    write_frames_csv(frames, path)
    written = pd.read_csv(path, dtype=str, keep_default_na=False)
    assert written["road"].tolist() == ["'=x", "N_in", "'=x"] and written["note"].tolist() == ["'@a", "b", ""]


@pytest.mark.parametrize(
    ("column", "value", "expected"),
    [
        ("annotator", "", "an annotator for a human decision"),
        ("updatedAt", "", "the time of a human decision"),
        ("updatedAt", "yesterday", "an ISO 8601 time"),
    ],
)
def test_inconsistent_rows_name_column_and_line(tmp_path: Path, column: str, value: str, expected: str) -> None:
    labels = _labels(["a", "b", "c"])
    labels.loc[2, column] = value
    path = tmp_path / "labels.csv"
    write_labels_csv(labels, path)
    with pytest.raises(DataFormatError, match=f"column '{column}', line 4: expected {expected}"):
        read_labels_csv(path)


def test_a_non_utf8_labels_file_names_its_line(tmp_path: Path) -> None:
    path = tmp_path / "labels.csv"
    write_labels_csv(_labels(["a", "b"]), path)
    path.write_bytes(path.read_bytes().replace(b",b\r\n", b",\xff\xfe\r\n"))
    with pytest.raises(DataFormatError, match="line 3: the file is not UTF-8"):
        read_labels_csv(path)


def test_writing_the_per_frame_csv_leaves_the_callers_frame_as_it_was(tmp_path: Path) -> None:
    frames = pd.DataFrame({"trackId": [1, 2], "road": pd.Categorical(["=x", "N_in"]), "note": ["@a", "b"]})
    before = frames.copy()
    write_frames_csv(frames, tmp_path / "frames.csv")
    pd.testing.assert_frame_equal(frames, before)


def test_names_read_back_and_a_row_naming_another_recording_is_refused_with_its_line(tmp_path: Path) -> None:
    from intent_core.errors import DataFormatError
    from intent_core.labelling.labels_csv import check_labels_identity

    labels = _labels(["a", "b", "c"]).assign(dataset="ind", recordingName=["07", "07", "=07"])
    path = tmp_path / "labels.csv"
    write_labels_csv(labels, path)
    assert path.read_text().splitlines()[0].endswith(",note,dataset,recordingName"), "the names after the contract's columns"
    again = read_labels_csv(path)
    assert again["recordingName"].tolist() == ["07", "07", "=07"], "escaped for spreadsheets and back, like every text cell"
    check_labels_identity(again.iloc[:2], path, {7: ("ind", "07")}, "data/sample")
    with pytest.raises(DataFormatError) as refused:
        check_labels_identity(again, path, {7: ("ind", "07")}, "data/sample")
    assert str(refused.value) == (
        "labels.csv, column 'recordingName', line 4: recording 07 is '=07' of ind here, but '07' of ind in data/sample "
        "(a number that meant another recording: nothing was imported)"
    )
    check_labels_identity(again, path, {8: ("ind", "08")}, "data/sample")  # a recording the folder lacks is another check's
    labels.drop(columns=["dataset"]).to_csv(path, index=False)
    with pytest.raises(DataFormatError, match=r"column 'recordingName' without its pair \(expected both of dataset, recordingName"):
        read_labels_csv(path)
