"""The labels CSV contract (one row per track) and the per-frame "filtered csv"."""

from __future__ import annotations

from pathlib import Path
from typing import Final

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pa_csv

from intent_core.constants import (
    EXCLUDED_BICYCLE,
    EXCLUDED_NONE,
    EXCLUDED_PEDESTRIAN,
    EXCLUDED_STATIONARY,
    MANEUVERS,
)
from intent_core.errors import DataFormatError
from intent_core.fileio import atomic_write

LABEL_COLUMNS: Final[tuple[str, ...]] = (
    "recordingId",
    "trackId",
    "class",
    "excluded",
    "entryRoad",
    "exitRoad",
    "maneuver",
    "eventFrame",
    "autoManeuver",
    "autoEventFrame",
    "status",
    "annotator",
    "updatedAt",
    "note",
)
STATUS_AUTO: Final[str] = "auto"
STATUSES: Final[tuple[str, ...]] = (STATUS_AUTO, "accepted", "corrected", "rejected")
EXCLUDED_REASONS: Final[tuple[str, ...]] = (EXCLUDED_NONE, EXCLUDED_PEDESTRIAN, EXCLUDED_BICYCLE, EXCLUDED_STATIONARY)
FRAME_LABEL_COLUMNS: Final[tuple[str, ...]] = ("road", "maneuver", "eventFrame", "excluded")
_TEXT_COLUMNS: Final[tuple[str, ...]] = (
    "class",
    "excluded",
    "entryRoad",
    "exitRoad",
    "maneuver",
    "autoManeuver",
    "status",
    "annotator",
    "updatedAt",
    "note",
)


def write_labels_csv(labels: pd.DataFrame, path: Path | str) -> None:
    """Write labels in the contract's column order; missing event frames are empty cells."""
    frame = labels[list(LABEL_COLUMNS)]
    atomic_write(Path(path), lambda name: frame.to_csv(name, index=False))


def read_labels_csv(path: Path | str) -> pd.DataFrame:
    """Read and check a labels CSV; every problem is one DataFormatError naming column and line."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "file not found (expected a labels CSV)")
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as error:
        raise DataFormatError(path, f"not a readable CSV file ({str(error).strip().splitlines()[0]})") from None
    missing = [column for column in LABEL_COLUMNS if column not in frame.columns]
    if missing:
        raise DataFormatError(path, f"missing column {', '.join(repr(m) for m in missing)} (expected {','.join(LABEL_COLUMNS)})")

    def check(column: str, valid: np.ndarray, expected: str) -> None:
        if not valid.all():
            index = int(np.flatnonzero(~valid)[0])
            raise DataFormatError(path, f"expected {expected}, found {frame[column].iloc[index]!r}", column=column, line=index + 2)

    for column in ("recordingId", "trackId"):
        check(column, frame[column].str.fullmatch(r"\d+").to_numpy(dtype=bool), "a non-negative integer")
    for column in ("eventFrame", "autoEventFrame"):
        check(column, frame[column].str.fullmatch(r"(\d+)?").to_numpy(dtype=bool), "an integer frame or an empty cell")
    excluded = frame["excluded"].to_numpy()
    check("excluded", np.isin(excluded, EXCLUDED_REASONS), f"one of {', '.join(repr(r) for r in EXCLUDED_REASONS)}")
    for column in ("maneuver", "autoManeuver"):
        allowed = np.isin(frame[column].to_numpy(), MANEUVERS) | ((frame[column] == "") & (frame["excluded"] != "")).to_numpy()
        check(column, allowed, f"one of {', '.join(MANEUVERS)} (empty only for excluded tracks)")
    check("status", np.isin(frame["status"].to_numpy(), STATUSES), f"one of {', '.join(STATUSES)}")
    duplicated = frame.duplicated(["recordingId", "trackId"]).to_numpy()
    check("trackId", ~duplicated, "one row per (recordingId, trackId)")

    typed = frame[list(LABEL_COLUMNS)].copy()
    typed["recordingId"] = typed["recordingId"].astype(np.int64)
    typed["trackId"] = typed["trackId"].astype(np.int64)
    for column in ("eventFrame", "autoEventFrame"):
        typed[column] = pd.to_numeric(typed[column].replace("", None)).astype("Int64")
    for column in _TEXT_COLUMNS:
        typed[column] = typed[column].astype(object)
    return typed


def write_frames_csv(frames: pd.DataFrame, path: Path | str) -> None:
    """Write the per-frame table fast (pyarrow); the nullable eventFrame becomes empty cells."""
    table = pa.Table.from_pandas(frames, preserve_index=False)
    columns = [column.cast(column.type.value_type) if pa.types.is_dictionary(column.type) else column for column in table.columns]
    table = pa.Table.from_arrays(columns, names=table.column_names)

    header = (",".join(table.column_names) + "\n").encode()

    def write(name: str) -> None:
        # Plain cells like inD's own files; only a value holding a comma or quote forces quoting.
        for quoting in ("none", "needed"):
            try:
                with open(name, "wb") as stream:
                    stream.write(header)
                    pa_csv.write_csv(table, stream, write_options=pa_csv.WriteOptions(include_header=False, quoting_style=quoting))
                return
            except pa.ArrowInvalid:
                continue

    atomic_write(Path(path), write)
