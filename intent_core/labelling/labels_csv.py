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
    STATUS_AUTO,
    STATUSES,
)
from intent_core.data.agents import AgentType, agent_types
from intent_core.errors import DataFormatError
from intent_core.fileio import atomic_write, first_non_utf8_line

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
IDENTITY_COLUMNS: Final[tuple[str, ...]] = ("dataset", "recordingName")
"""What a recording is known by, after the contract's columns (added in the third round, so a CSV
without them still reads): the dataset's registry name and the recording's own name in it (inD:
``07``; INTERACTION: ``<scenario>/NNN``). ``recordingId`` is the number derived from them."""
MAX_IDENTITY_CHARS: Final[int] = 255
EXCLUDED_REASONS: Final[tuple[str, ...]] = (EXCLUDED_NONE, EXCLUDED_PEDESTRIAN, EXCLUDED_BICYCLE, EXCLUDED_STATIONARY)
MAX_LABELS_CSV_BYTES: Final[int] = 50 * 1024 * 1024
"""Largest labels CSV read (one row per track: all of inD is about 1 MB)."""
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


SPREADSHEET_TRIGGERS: Final[tuple[str, ...]] = ("=", "+", "-", "@", "\t", "\r")
"""A cell starting with one of these is run as a formula by spreadsheet programs (OWASP CSV injection)."""
_ESCAPE_QUOTE: Final[str] = "'"
# A cell is escaped when it starts with a trigger, or with quotes before one: then the quote that
# import strips again is always the one export added, and the round trip is exact.
_NEEDS_ESCAPE: Final[str] = "^'*[=+\\-@\t\r]"


def escape_spreadsheet_cells(values: pd.Series) -> pd.Series:
    """Text cells safe to open in a spreadsheet: a leading ``'`` before any formula trigger."""
    text = values.astype(object).where(values.notna(), "").astype(str)
    return text.where(~text.str.contains(_NEEDS_ESCAPE, regex=True), _ESCAPE_QUOTE + text)


def unescape_spreadsheet_cells(values: pd.Series) -> pd.Series:
    """The inverse of :func:`escape_spreadsheet_cells`."""
    escaped = values.str.startswith(_ESCAPE_QUOTE) & values.str.slice(1).str.contains(_NEEDS_ESCAPE, regex=True)
    return values.where(~escaped, values.str.slice(1))


def labels_csv_text(labels: pd.DataFrame) -> str:
    """The labels CSV (contract column order, spreadsheet-safe text cells, empty missing frames)."""
    identity = [column for column in IDENTITY_COLUMNS if column in labels.columns]
    frame = labels[[*LABEL_COLUMNS, *identity]].copy()
    for column in [*_TEXT_COLUMNS, *identity]:
        frame[column] = escape_spreadsheet_cells(frame[column])
    # CRLF (RFC 4180): the csv writer then quotes a cell holding a lone CR, which readers would
    # otherwise take for the end of the row.
    return str(frame.to_csv(index=False, lineterminator="\r\n"))


def write_labels_csv(labels: pd.DataFrame, path: Path | str) -> None:
    """Write :func:`labels_csv_text` atomically."""
    text = labels_csv_text(labels)
    atomic_write(Path(path), lambda name: Path(name).write_bytes(text.encode("utf-8")))


def read_labels_csv(path: Path | str) -> pd.DataFrame:
    """Read and check a labels CSV; every problem is one DataFormatError naming column and line.
    The frame has LABEL_COLUMNS, then IDENTITY_COLUMNS where the file has them."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "file not found (expected a labels CSV)")
    if path.stat().st_size > MAX_LABELS_CSV_BYTES:
        raise DataFormatError(path, f"the file has {path.stat().st_size:,} bytes (at most {MAX_LABELS_CSV_BYTES:,} for a labels CSV)")
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    except UnicodeDecodeError:
        raise DataFormatError(path, "the file is not UTF-8 text (a labels CSV is UTF-8)", line=first_non_utf8_line(path)) from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as error:
        raise DataFormatError(path, f"not a readable CSV file ({str(error).strip().splitlines()[0]})") from None
    missing = [column for column in LABEL_COLUMNS if column not in frame.columns]
    if missing:
        raise DataFormatError(path, f"missing column {', '.join(repr(m) for m in missing)} (expected {','.join(LABEL_COLUMNS)})")

    identity = [column for column in IDENTITY_COLUMNS if column in frame.columns]
    if len(identity) == 1:
        raise DataFormatError(path, f"column {identity[0]!r} without its pair (expected both of {', '.join(IDENTITY_COLUMNS)}, or neither)")

    def check(column: str, valid: np.ndarray, expected: str) -> None:
        if not valid.all():
            index = int(np.flatnonzero(~valid)[0])
            raise DataFormatError(path, f"expected {expected}, found {frame[column].iloc[index]!r}", column=column, line=index + 2)

    # At most 15 digits: every id and frame stays exact in int64 and float64.
    for column in ("recordingId", "trackId"):
        check(column, frame[column].str.fullmatch(r"\d{1,15}").to_numpy(dtype=bool), "a non-negative integer of at most 15 digits")
    for column in ("eventFrame", "autoEventFrame"):
        check(column, frame[column].str.fullmatch(r"(\d{1,15})?").to_numpy(dtype=bool), "an integer frame or an empty cell")
    excluded = frame["excluded"].to_numpy()
    check("excluded", np.isin(excluded, EXCLUDED_REASONS), f"one of {', '.join(repr(r) for r in EXCLUDED_REASONS)}")
    for column in ("maneuver", "autoManeuver"):
        allowed = np.isin(frame[column].to_numpy(), MANEUVERS) | ((frame[column] == "") & (frame["excluded"] != EXCLUDED_NONE)).to_numpy()
        check(column, allowed, f"one of {', '.join(MANEUVERS)} (empty only for excluded tracks)")
    check("status", np.isin(frame["status"].to_numpy(), STATUSES), f"one of {', '.join(STATUSES)}")
    duplicated = frame.duplicated(["recordingId", "trackId"]).to_numpy()
    check("trackId", ~duplicated, "one row per (recordingId, trackId)")
    for column in identity:
        check(column, (frame[column].str.len() <= MAX_IDENTITY_CHARS).to_numpy(), f"at most {MAX_IDENTITY_CHARS} characters")
    for column in [*_TEXT_COLUMNS, *identity]:
        frame[column] = unescape_spreadsheet_cells(frame[column])
    decided = (frame["status"] != STATUS_AUTO).to_numpy()
    check("annotator", ~decided | (frame["annotator"].str.strip() != "").to_numpy(), "an annotator for a human decision (status not auto)")
    check("updatedAt", ~decided | (frame["updatedAt"].str.strip() != "").to_numpy(), "the time of a human decision (status not auto)")
    check(
        "updatedAt",
        (frame["updatedAt"] == "").to_numpy() | _is_iso_time(frame["updatedAt"]),
        "an ISO 8601 time such as 2026-05-01T12:00:00+00:00",
    )
    # The CSV's class is the dataset's own name: read by canonical name, as without an adapter.
    types = agent_types(frame["class"])
    for agent_type, reason in ((AgentType.PEDESTRIAN, EXCLUDED_PEDESTRIAN), (AgentType.BICYCLE, EXCLUDED_BICYCLE)):
        check(
            "excluded",
            (types != agent_type.value) | (frame["excluded"] == reason).to_numpy(),
            f"{reason!r} for a {agent_type.value} track",
        )

    typed = frame[[*LABEL_COLUMNS, *identity]].copy()
    typed["recordingId"] = typed["recordingId"].astype(np.int64)
    typed["trackId"] = typed["trackId"].astype(np.int64)
    for column in ("eventFrame", "autoEventFrame"):
        typed[column] = pd.to_numeric(typed[column].replace("", None)).astype("Int64")
    for column in [*_TEXT_COLUMNS, *identity]:
        typed[column] = typed[column].astype(object)
    return typed


def _is_iso_time(values: pd.Series) -> np.ndarray:
    return np.asarray(pd.to_datetime(values, errors="coerce", format="ISO8601", utc=True).notna().to_numpy())


def write_frames_csv(frames: pd.DataFrame, path: Path | str) -> None:
    """Write the per-frame table fast (pyarrow); the nullable eventFrame becomes empty cells."""
    # Shallow: only the text columns are replaced, never written into; the caller's frame is untouched.
    frames = frames.copy(deep=False)
    for column in frames.columns:
        if isinstance(frames[column].dtype, pd.CategoricalDtype) and pd.api.types.is_string_dtype(frames[column].cat.categories.dtype):
            frames[column] = frames[column].cat.rename_categories(
                escape_spreadsheet_cells(pd.Series(frames[column].cat.categories)).to_list()
            )
        elif frames[column].dtype == object or pd.api.types.is_string_dtype(frames[column].dtype):
            # Per distinct value, not per row: a road column has a handful of values over 1M rows.
            codes, uniques = pd.factorize(frames[column])
            escaped = escape_spreadsheet_cells(pd.Series(uniques, dtype=object)).to_numpy(dtype=object)
            frames[column] = np.where(codes >= 0, escaped[np.maximum(codes, 0)], None)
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


def check_labels_against_tracks(labels: pd.DataFrame, path: Path | str, tracks: pd.DataFrame, source: str) -> None:
    """Refuse label rows for unknown recordings or tracks and event frames outside their track.

    ``labels`` as :func:`read_labels_csv` returns it (row i is line i + 2 of ``path``); ``tracks``
    has recordingId, trackId, initialFrame, finalFrame (frames may be NA where ``source`` does not
    know them). Only recordings in ``tracks`` are checked against their tracks.
    """
    path = Path(path)
    known = tracks.assign(_known=True)
    merged = labels[["recordingId", "trackId", "eventFrame", "autoEventFrame"]].merge(
        known, on=["recordingId", "trackId"], how="left", sort=False
    )
    recording_known = labels["recordingId"].isin(tracks["recordingId"]).to_numpy()
    missing = recording_known & merged["_known"].isna().to_numpy()
    if missing.any():
        index = int(np.flatnonzero(missing)[0])
        raise DataFormatError(
            path, f"track {labels['trackId'].iloc[index]} is not in recording {labels['recordingId'].iloc[index]:02d} of {source}",
            column="trackId", line=index + 2,
        )  # fmt: skip
    for column in ("eventFrame", "autoEventFrame"):
        frame = merged[column].astype("Float64")
        low, high = merged["initialFrame"].astype("Float64"), merged["finalFrame"].astype("Float64")
        outside = ((frame < low) | (frame > high)).fillna(False).to_numpy(dtype=bool)
        if outside.any():
            index = int(np.flatnonzero(outside)[0])
            raise DataFormatError(
                path,
                f"frame {int(frame.iloc[index])} lies outside track {labels['trackId'].iloc[index]} "
                f"(frames {int(low.iloc[index])}–{int(high.iloc[index])} in {source})",
                column=column, line=index + 2,
            )  # fmt: skip


def check_labels_identity(labels: pd.DataFrame, path: Path | str, known: dict[int, tuple[str, str]], source: str) -> None:
    """Refuse the first row whose IDENTITY_COLUMNS name another recording than the one ``source``
    holds under its ``recordingId`` (``known``: number -> (dataset, recording name)). Rows without
    names (a CSV from before the third round) are not checked."""
    if not set(IDENTITY_COLUMNS) <= set(labels.columns):
        return
    for recording_id, rows in labels.groupby("recordingId", sort=False):
        named = rows[(rows["dataset"] != "") | (rows["recordingName"] != "")]
        expected = known.get(int(recording_id))
        if expected is None or named.empty:
            continue
        wrong = named[(named["dataset"] != expected[0]) | (named["recordingName"] != expected[1])]
        if len(wrong):
            row = wrong.iloc[0]
            raise DataFormatError(
                Path(path),
                f"recording {int(recording_id):02d} is {row['recordingName']!r} of {row['dataset'] or 'no dataset'} here, "
                f"but {expected[1]!r} of {expected[0]} in {source} (a number that meant another recording: nothing was imported)",
                column="recordingName",
                line=int(wrong.index[0]) + 2,
            )
