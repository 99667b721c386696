"""The inD adapter: find, parse, validate and cache inD-format recordings.

Parsing uses pyarrow's multi-threaded CSV reader. Every check is vectorised over the rows; a row
number is only searched for once a check has failed. A validated recording is cached in the
workspace by the shared parse cache (:mod:`intent_core.data.cache`, keyed by the source files'
size and modification time), so a reload skips both parsing and validation.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar, Final, Literal

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pa_csv

from intent_core.data.adapter import DatasetAdapter, RecordingSource
from intent_core.data.agents import AgentType, agent_types, is_vulnerable
from intent_core.data.cache import ParsedTables, cached_parse
from intent_core.data.recording import Recording, RecordingMeta, track_runs
from intent_core.errors import DataFormatError, DatasetFolderError
from intent_core.fileio import first_non_utf8_line

if TYPE_CHECKING:
    from intent_core.maps.lanelet_map import LaneletMap

ColumnKind = Literal["int", "float", "str"]

IND_FRAME_RATE_HZ: Final[float] = 25.0
"""inD's nominal frame rate; the authoritative value is each recording's ``frameRate``."""
IND_BACKGROUND_SCALE_DOWN: Final[float] = 12.0
"""Scale-down factor of the official inD background images against ``orthoPxToMeter``."""
IND_CLASS_MAP: Final[dict[str, AgentType]] = {
    "car": AgentType.CAR,
    "truck_bus": AgentType.TRUCK_BUS,
    "pedestrian": AgentType.PEDESTRIAN,
    "bicycle": AgentType.BICYCLE,
}
IND_LOCATION_NAMES: Final[dict[int, str]] = {1: "Bendplatz", 2: "Frankenburg", 3: "Heckstrasse", 4: "Aseag"}
"""inD's four intersections, by locationId."""


@dataclass(frozen=True)
class ColumnSpec:
    """One column of an inD file: its kind and whether every value must be present and finite."""

    name: str
    kind: ColumnKind
    required_finite: bool = True
    single_precision: bool = False
    """A float kept as float32 (7 significant digits): half the memory, for quantities that a
    drone's tracker measures far less precisely than that (headings, sizes, velocities,
    accelerations). Positions stay float64."""

    @property
    def arrow_type(self) -> pa.DataType:
        """The type this column is parsed to and kept as."""
        if self.kind == "int":
            return pa.int64()
        if self.kind == "float":
            return pa.float32() if self.single_precision else pa.float64()
        return pa.string()


TRACKS_COLUMNS: Final[tuple[ColumnSpec, ...]] = (
    ColumnSpec("recordingId", "int"),
    ColumnSpec("trackId", "int"),
    ColumnSpec("frame", "int"),
    ColumnSpec("trackLifetime", "int"),
    ColumnSpec("xCenter", "float"),
    ColumnSpec("yCenter", "float"),
    ColumnSpec("heading", "float", single_precision=True),
    ColumnSpec("width", "float", single_precision=True),
    ColumnSpec("length", "float", single_precision=True),
    ColumnSpec("xVelocity", "float", single_precision=True),
    ColumnSpec("yVelocity", "float", single_precision=True),
    ColumnSpec("xAcceleration", "float", single_precision=True),
    ColumnSpec("yAcceleration", "float", single_precision=True),
    ColumnSpec("lonVelocity", "float", single_precision=True),
    ColumnSpec("latVelocity", "float", single_precision=True),
    ColumnSpec("lonAcceleration", "float", single_precision=True),
    ColumnSpec("latAcceleration", "float", single_precision=True),
)

TRACKS_META_COLUMNS: Final[tuple[ColumnSpec, ...]] = (
    ColumnSpec("recordingId", "int"),
    ColumnSpec("trackId", "int"),
    ColumnSpec("initialFrame", "int"),
    ColumnSpec("finalFrame", "int"),
    ColumnSpec("numFrames", "int"),
    ColumnSpec("width", "float"),
    ColumnSpec("length", "float"),
    ColumnSpec("class", "str"),
)

RECORDING_META_COLUMNS: Final[tuple[ColumnSpec, ...]] = (
    ColumnSpec("recordingId", "int"),
    ColumnSpec("locationId", "int"),
    ColumnSpec("frameRate", "float"),
    ColumnSpec("speedLimit", "float", required_finite=False),
    ColumnSpec("weekday", "str", required_finite=False),
    ColumnSpec("startTime", "str", required_finite=False),
    ColumnSpec("duration", "float", required_finite=False),
    ColumnSpec("numTracks", "int", required_finite=False),
    ColumnSpec("numVehicles", "int", required_finite=False),
    ColumnSpec("numVRUs", "int", required_finite=False),
    ColumnSpec("latLocation", "float", required_finite=False),
    ColumnSpec("lonLocation", "float", required_finite=False),
    ColumnSpec("xUtmOrigin", "float", required_finite=False),
    ColumnSpec("yUtmOrigin", "float", required_finite=False),
    ColumnSpec("orthoPxToMeter", "float"),
)

FILE_KINDS: Final[tuple[str, ...]] = ("recordingMeta", "tracksMeta", "tracks")
BACKGROUND_KIND: Final[str] = "background"
_FILE_PATTERN: Final[re.Pattern[str]] = re.compile(r"^(\d{2})_(recordingMeta|tracksMeta|tracks)\.csv$")
_CACHE_FORMAT_VERSION: Final[int] = 4
"""inD's entries in the shared parse cache (:mod:`intent_core.data.cache`; 4: that cache's layout)."""
# Plausible bounds: inD records at 25 Hz with orthoPxToMeter about 0.01; INTERACTION is 10 Hz.
MIN_FRAME_RATE_HZ: Final[float] = 1.0
MAX_FRAME_RATE_HZ: Final[float] = 120.0
MAX_ORTHO_PX_TO_METER: Final[float] = 1.0
MAX_EXACT_INTEGER: Final[int] = 2**53
"""Largest integer a float64 holds exactly; ids and frames beyond it cannot be real."""
MAX_RECORDING_S: Final[float] = 24 * 3600.0
"""Longest recording accepted when the meta gives no duration (inD's are about 15–20 minutes)."""
FRAME_SLACK_S: Final[float] = 1.0
"""How far past the meta's duration a frame may lie (rounding of the duration)."""
MAX_BACKGROUND_PIXELS: Final[int] = 64_000_000
"""Largest background image opened (inD's are about 1.5 megapixels); more is a decompression bomb."""
_PNG_SIGNATURE: Final[bytes] = b"\x89PNG\r\n\x1a\n"
_FIRST_DATA_LINE: Final[int] = 2  # line 1 is the header


def _line_of(row_index: int) -> int:
    return row_index + _FIRST_DATA_LINE


def _arrow_types(specs: tuple[ColumnSpec, ...]) -> dict[str, pa.DataType]:
    """The column types to parse with: each column's own (int64, float32 or float64, string)."""
    return {spec.name: spec.arrow_type for spec in specs}


def _read_csv_table(path: Path, specs: tuple[ColumnSpec, ...] = ()) -> pa.Table:
    """Parse a CSV with pyarrow, turning every failure into one DataFormatError.

    With the expected columns' types given, pyarrow skips type inference: a cold parse of 1M rows
    takes 0.32 s instead of 0.68 s, as fast as ``pandas.read_csv``. A value that does not convert
    (text in a number column, a fraction in an integer one) makes it read again untyped, so the
    checks below can name the bad line instead of pyarrow's generic conversion error."""
    if specs:
        try:
            return _read_csv_table_with(path, pa_csv.ConvertOptions(strings_can_be_null=True, column_types=_arrow_types(specs)))
        except DataFormatError:
            pass
    return _read_csv_table_with(path, pa_csv.ConvertOptions(strings_can_be_null=True))


def _read_csv_table_with(path: Path, convert_options: pa_csv.ConvertOptions) -> pa.Table:
    """One pyarrow parse of ``path``; every failure is one DataFormatError."""
    if not path.is_file():
        raise DataFormatError(path, f"file not found in {path.parent} (expected it beside the other files of the recording)")
    with path.open("rb") as handle:
        head = handle.read(4096)
    if not head.strip():
        raise DataFormatError(path, "the file is empty (expected a header line and data rows)")
    try:
        table = pa_csv.read_csv(
            path, read_options=pa_csv.ReadOptions(use_threads=True, block_size=1 << 22), convert_options=convert_options
        )
    except (pa.ArrowInvalid, pa.ArrowTypeError, UnicodeDecodeError) as error:
        _refuse_non_utf8(path)
        detail = str(error).strip().splitlines()[0]
        raise DataFormatError(path, f"not a readable CSV file ({detail})") from None
    # pyarrow reads a column with bytes that are not UTF-8 as binary instead of failing, and a
    # header with such bytes fails only when its names are decoded.
    try:
        binary = any(pa.types.is_binary(field.type) or pa.types.is_large_binary(field.type) for field in table.schema)
        table.column_names  # noqa: B018 - decoding the header is the check
    except UnicodeDecodeError:
        binary = True
    if binary:
        _refuse_non_utf8(path)
        raise DataFormatError(path, "holds binary data (expected UTF-8 CSV text)")
    return table


def _refuse_non_utf8(path: Path) -> None:
    line = first_non_utf8_line(path)
    if line is not None:
        raise DataFormatError(path, "bytes that are not UTF-8 text (inD files are UTF-8 CSV)", line=line)


MAX_LOOKUP_ID: Final[int] = 50_000_000
"""Up to this id, membership is one table lookup per row (np.isin sorts all the rows instead)."""


def _member(values: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """``np.isin(values, allowed)`` for integer ids, shape (N,), by a lookup table when the ids are
    small non-negative numbers (track ids are): 1M rows in a few milliseconds instead of 40."""
    if len(allowed) == 0 or len(values) == 0:
        return np.zeros(len(values), dtype=bool)
    low, high = int(allowed.min()), int(allowed.max())
    if low < 0 or high > MAX_LOOKUP_ID:
        return np.isin(values, allowed)
    table = np.zeros(high + 2, dtype=bool)
    table[allowed] = True
    # Anything outside 0..high looks up the always-False last slot.
    index = np.where((values >= 0) & (values <= high), values, high + 1)
    return table[index]


def _first_index(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def _refuse_first(path: Path, bad: np.ndarray, problem: Callable[[int], str], column: str) -> None:
    """Raise for the first row where ``bad`` holds: ``problem(row)`` is the sentence, with its line."""
    if bad.any():
        index = _first_index(bad)
        raise DataFormatError(path, problem(index), column=column, line=_line_of(index))


def _is_parsed(column: pa.ChunkedArray, spec: ColumnSpec) -> bool:
    """Whether the typed read already gave a numeric column its final type with every value present:
    then only its finiteness is left to check, after the one conversion to pandas."""
    return spec.kind != "str" and column.type == spec.arrow_type and column.null_count == 0


def _check_finite(path: Path, values: np.ndarray, spec: ColumnSpec) -> None:
    """A DataFormatError naming the first NaN or infinite value of a column that must be finite."""
    if spec.required_finite and values.dtype.kind == "f":
        non_finite = ~np.isfinite(values)
        if non_finite.any():
            index = _first_index(non_finite)
            found = "an empty or NaN value" if np.isnan(values[index]) else f"{values[index]}"
            raise DataFormatError(path, f"expected a finite number, found {found}", column=spec.name, line=_line_of(index))


def _coerce_column(path: Path, column: pa.ChunkedArray, spec: ColumnSpec) -> np.ndarray:
    """One column that the typed read could not give its final type (text, an untyped read, empty
    cells) as a numpy array of its kind, or a DataFormatError naming the first bad line."""
    if spec.kind == "str":
        values = column.cast(pa.string()).to_numpy(zero_copy_only=False)
        if spec.required_finite:
            missing = pd.isna(values) | (pd.Series(values, dtype=object).astype(str).str.strip() == "").to_numpy()
            if missing.any():
                raise DataFormatError(path, "empty value (expected text)", column=spec.name, line=_line_of(_first_index(missing)))
        return np.where(pd.isna(values), "", values).astype(object)

    if (pa.types.is_integer(column.type) or pa.types.is_floating(column.type)) and column.null_count == 0:
        values = column.to_numpy()
        if pa.types.is_integer(column.type):
            # Integers are finite and integral by construction: nothing left to check.
            return np.asarray(
                values.astype(np.int64, copy=False) if spec.kind == "int" else values.astype(spec.arrow_type.to_pandas_dtype())
            )
        values = values.astype(np.float64, copy=False)
    elif pa.types.is_string(column.type) or pa.types.is_large_string(column.type):
        text = pd.Series(column.to_numpy(zero_copy_only=False), dtype=object)
        numbers = pd.to_numeric(text, errors="coerce")
        bad = (numbers.isna() & text.notna()).to_numpy()
        if bad.any():
            index = _first_index(bad)
            raise DataFormatError(
                path,
                f"expected a number, found {text.iloc[index]!r}",
                column=spec.name,
                line=_line_of(index),
            )
        values = numbers.to_numpy(dtype=float)
    elif pa.types.is_null(column.type):
        values = np.full(len(column), np.nan)
    elif pa.types.is_integer(column.type) or pa.types.is_floating(column.type) or pa.types.is_boolean(column.type):
        values = column.to_numpy(zero_copy_only=False).astype(float)
    else:
        raise DataFormatError(path, f"expected numbers, found values of type {column.type}", column=spec.name)

    _check_finite(path, values, spec)
    if spec.kind == "int":
        fractional = np.isfinite(values) & (values != np.round(values))
        if fractional.any():
            index = _first_index(fractional)
            raise DataFormatError(path, f"expected an integer, found {values[index]}", column=spec.name, line=_line_of(index))
        huge = np.isfinite(values) & (np.abs(values) > MAX_EXACT_INTEGER)
        if huge.any():
            index = _first_index(huge)
            raise DataFormatError(
                path, f"integer {values[index]:.0f} is too large (at most {MAX_EXACT_INTEGER})", column=spec.name, line=_line_of(index)
            )
        if spec.required_finite:
            return np.asarray(values.astype(np.int64))
    return np.asarray(values.astype(spec.arrow_type.to_pandas_dtype()) if spec.kind == "float" else values)


def _parse_file(path: Path, specs: tuple[ColumnSpec, ...], format_name: str = "inD") -> pd.DataFrame:
    """Read a CSV, check its schema and return it typed, extra columns kept after the known ones."""
    table = _read_csv_table(path, specs)
    names = table.column_names
    missing = [spec.name for spec in specs if spec.name not in names]
    if missing:
        expected = ", ".join(spec.name for spec in specs)
        raise DataFormatError(
            path,
            f"missing column{'s' if len(missing) > 1 else ''} {', '.join(repr(m) for m in missing)} "
            f"(expected the {format_name} columns {expected})",
        )
    known = {spec.name for spec in specs}
    table = table.select([*(spec.name for spec in specs), *(name for name in names if name not in known)])
    for index, spec in enumerate(specs):
        column = table.column(index)
        if not _is_parsed(column, spec):
            values = _coerce_column(path, column, spec)
            table = table.set_column(index, spec.name, pa.array(values, type=pa.string()) if values.dtype == object else pa.array(values))
    # The one copy of the data: one block per column (pandas wraps the arrays instead of copying
    # them into 2-D blocks), each arrow column freed as soon as it is converted.
    frame = table.to_pandas(split_blocks=True, self_destruct=True)
    del table
    for spec in specs:
        if spec.kind == "float":
            _check_finite(path, frame[spec.name].to_numpy(), spec)
    return frame


def _check_single_recording_id(path: Path, frame: pd.DataFrame, expected: int, meta_path: Path) -> None:
    ids = frame["recordingId"].to_numpy()
    differs = ids != expected
    if differs.any():
        index = _first_index(differs)
        raise DataFormatError(
            path,
            f"recordingId {ids[index]} differs from recordingId {expected} in {meta_path.name}",
            column="recordingId",
            line=_line_of(index),
        )


def _parse_recording_meta(path: Path) -> RecordingMeta:
    frame = _parse_file(path, RECORDING_META_COLUMNS)
    if len(frame) == 0:
        raise DataFormatError(path, "no data row (expected one row describing the recording)")
    if len(frame) > 1:
        raise DataFormatError(path, f"{len(frame)} data rows (expected exactly one)", line=_line_of(1))
    row = frame.iloc[0]
    for column in ("frameRate", "orthoPxToMeter"):
        if not row[column] > 0:
            raise DataFormatError(path, f"expected a positive number, found {row[column]}", column=column, line=2)
    if not MIN_FRAME_RATE_HZ <= row["frameRate"] <= MAX_FRAME_RATE_HZ:
        raise DataFormatError(
            path, f"implausible frame rate {row['frameRate']} (expected {MIN_FRAME_RATE_HZ:g} to {MAX_FRAME_RATE_HZ:g} Hz; inD has 25)",
            column="frameRate", line=2,
        )  # fmt: skip
    if not row["orthoPxToMeter"] <= MAX_ORTHO_PX_TO_METER:
        raise DataFormatError(
            path, f"implausible {row['orthoPxToMeter']} metres per pixel (expected at most {MAX_ORTHO_PX_TO_METER:g}; inD has about 0.01)",
            column="orthoPxToMeter", line=2,
        )  # fmt: skip
    known = {spec.name for spec in RECORDING_META_COLUMNS}

    def _int_or_zero(value: object) -> int:
        number = float(value)  # type: ignore[arg-type]
        return int(number) if np.isfinite(number) else 0

    return RecordingMeta(
        recording_id=int(row["recordingId"]),
        location_id=int(row["locationId"]),
        frame_rate_hz=float(row["frameRate"]),
        speed_limit_mps=float(row["speedLimit"]),
        weekday=str(row["weekday"]),
        start_time=str(row["startTime"]),
        duration_s=float(row["duration"]),
        num_tracks=_int_or_zero(row["numTracks"]),
        num_vehicles=_int_or_zero(row["numVehicles"]),
        num_vrus=_int_or_zero(row["numVRUs"]),
        lat_location=float(row["latLocation"]),
        lon_location=float(row["lonLocation"]),
        x_utm_origin=float(row["xUtmOrigin"]),
        y_utm_origin=float(row["yUtmOrigin"]),
        ortho_px_to_meter=float(row["orthoPxToMeter"]),
        extra={key: row[key] for key in frame.columns if key not in known},
        background_scale_down=IND_BACKGROUND_SCALE_DOWN,
    )


def _parse_tracks_meta(
    path: Path, meta: RecordingMeta, meta_path: Path, class_map: dict[str, AgentType] = IND_CLASS_MAP, title: str = "inD"
) -> pd.DataFrame:
    frame = _parse_file(path, TRACKS_META_COLUMNS)
    _check_single_recording_id(path, frame, meta.recording_id, meta_path)
    track_ids = frame["trackId"].to_numpy()
    order = np.argsort(track_ids, kind="stable")
    duplicated = np.zeros(len(frame), dtype=bool)
    duplicated[order[1:]] = track_ids[order[1:]] == track_ids[order[:-1]]
    if duplicated.any():
        index = _first_index(duplicated)
        raise DataFormatError(
            path, f"trackId {track_ids[index]} appears twice (expected one row per track)", column="trackId", line=_line_of(index)
        )
    classes = frame["class"].to_numpy()
    _refuse_first(
        path,
        ~np.isin(classes, list(class_map)),
        lambda i: f"unknown class {classes[i]!r} ({title}'s classes are {', '.join(class_map)})",
        "class",
    )
    vehicle = ~is_vulnerable(agent_types(classes, class_map))
    for column in ("width", "length"):
        sizes = frame[column].to_numpy()
        _refuse_first(
            path,
            vehicle & ~(sizes > 0),
            lambda i, c=column, v=sizes: f"{c} {v[i]} of a {classes[i]} (expected a positive size in metres)",  # type: ignore[misc]
            column,
        )
    initial, final, count = (frame[c].to_numpy() for c in ("initialFrame", "finalFrame", "numFrames"))
    for column, bad, expected in (
        ("finalFrame", final < initial, "at least initialFrame"),
        ("numFrames", count != final - initial + 1, "finalFrame - initialFrame + 1"),
    ):
        values = frame[column].to_numpy()
        _refuse_first(path, bad, lambda i, v=values, e=expected: f"found {v[i]} (expected {e})", column)  # type: ignore[misc]
    return frame.iloc[order].reset_index(drop=True)


def _parse_tracks(
    path: Path,
    meta: RecordingMeta,
    meta_path: Path,
    tracks_meta: pd.DataFrame,
    tracks_meta_path: Path,
    class_map: dict[str, AgentType] = IND_CLASS_MAP,
) -> pd.DataFrame:
    frame = _parse_file(path, TRACKS_COLUMNS)
    _check_single_recording_id(path, frame, meta.recording_id, meta_path)
    track_ids = frame["trackId"].to_numpy()
    frames = frame["frame"].to_numpy()

    negative = frames < 0
    if negative.any():
        index = _first_index(negative)
        raise DataFormatError(path, f"frame {frames[index]} is negative (frames are 0-based)", column="frame", line=_line_of(index))

    known_ids = tracks_meta["trackId"].to_numpy()
    unknown = ~_member(track_ids, known_ids)
    if unknown.any():
        index = _first_index(unknown)
        raise DataFormatError(
            path,
            f"trackId {track_ids[index]} is not listed in {tracks_meta_path.name}",
            column="trackId",
            line=_line_of(index),
        )

    already_sorted = len(frame) < 2 or bool(
        np.all((track_ids[1:] > track_ids[:-1]) | ((track_ids[1:] == track_ids[:-1]) & (frames[1:] >= frames[:-1])))
    )
    order = np.arange(len(frame)) if already_sorted else np.lexsort((frames, track_ids))
    sorted_ids, sorted_frames = track_ids[order], frames[order]
    same = (sorted_ids[1:] == sorted_ids[:-1]) & (sorted_frames[1:] == sorted_frames[:-1])
    if same.any():
        # Report the later of the two rows in file order: that is the duplicate.
        pair = _first_index(same)
        index = int(max(order[pair], order[pair + 1]))
        raise DataFormatError(
            path,
            f"trackId {track_ids[index]} has frame {frames[index]} twice (expected one row per track and frame)",
            column="frame",
            line=_line_of(index),
        )
    vehicle_ids = tracks_meta.loc[~is_vulnerable(agent_types(tracks_meta["class"], class_map)), "trackId"].to_numpy()
    is_vehicle = _member(track_ids, vehicle_ids)
    for column in ("width", "length"):
        sizes = frame[column].to_numpy()
        _refuse_first(
            path,
            is_vehicle & ~(sizes > 0),
            lambda i, c=column, v=sizes: f"{c} {v[i]} of vehicle track {track_ids[i]} (expected a positive size in metres)",  # type: ignore[misc]
            column,
        )
    _check_frame_bound(path, frames, meta)
    _check_against_tracks_meta(path, sorted_ids, sorted_frames, order, tracks_meta, tracks_meta_path)
    if not already_sorted:
        frame = frame.iloc[order].reset_index(drop=True)
    return frame


def _check_frame_bound(path: Path, frames: np.ndarray, meta: RecordingMeta) -> None:
    """A frame far past the recording's end would make playback allocate for every frame up to it."""
    duration_s = meta.duration_s if np.isfinite(meta.duration_s) and meta.duration_s > 0 else MAX_RECORDING_S
    limit = int(np.ceil((min(duration_s, MAX_RECORDING_S) + FRAME_SLACK_S) * meta.frame_rate_hz))
    _refuse_first(
        path, frames > limit,
        lambda i: f"frame {frames[i]} lies past the recording's end (duration {duration_s:g} s at {meta.frame_rate_hz:g} Hz: at most frame {limit})",
        "frame",
    )  # fmt: skip


def _check_against_tracks_meta(
    path: Path, sorted_ids: np.ndarray, sorted_frames: np.ndarray, order: np.ndarray, tracks_meta: pd.DataFrame, tracks_meta_path: Path
) -> None:
    """Every track of tracksMeta has rows, and its initialFrame, finalFrame and numFrames are theirs."""
    meta_ids = tracks_meta["trackId"].to_numpy()
    first_rows, last_rows = track_runs(sorted_ids)
    without_rows = ~_member(meta_ids, sorted_ids[first_rows])
    _refuse_first(
        tracks_meta_path,
        without_rows,
        lambda i: f"trackId {meta_ids[i]} has no rows in {path.name} (expected every listed track to have rows)",
        "trackId",
    )
    # tracks_meta is sorted by trackId, and so are the runs of the rows: they line up one to one.
    for column, actual in (
        ("initialFrame", sorted_frames[first_rows]),
        ("finalFrame", sorted_frames[last_rows]),
        ("numFrames", last_rows - first_rows + 1),
    ):
        expected = tracks_meta[column].to_numpy()
        _refuse_first(
            tracks_meta_path, actual != expected,
            lambda i, c=column, e=expected, a=actual: f"trackId {meta_ids[i]} has {c} {e[i]}, but its rows in {path.name} give {a[i]}",  # type: ignore[misc]
            column,
        )  # fmt: skip


class IndAdapter(DatasetAdapter):
    """Reads the inD format (and levelXdata files with extra columns)."""

    name: ClassVar[str] = "ind"
    title: ClassVar[str] = "inD"
    frame_rate_hz: ClassVar[float] = IND_FRAME_RATE_HZ
    background_scale_down: ClassVar[float] = IND_BACKGROUND_SCALE_DOWN
    class_map: ClassVar[dict[str, AgentType]] = IND_CLASS_MAP
    location_names: ClassVar[dict[int, str]] = IND_LOCATION_NAMES

    def find_recordings(self, folder: Path) -> list[RecordingSource]:
        """The recordings in ``folder``: each ``NN_tracks.csv`` with its meta files, sorted by id."""
        folder = Path(folder)
        if not folder.exists():
            raise DatasetFolderError(f"Data folder {folder} does not exist (expected a folder of inD recordings such as 07_tracks.csv).")
        if not folder.is_dir():
            raise DatasetFolderError(f"Data path {folder} is a file, not a folder of inD recordings.")
        found: dict[str, dict[str, Path]] = {}
        for entry in folder.iterdir():
            match = _FILE_PATTERN.match(entry.name)
            if match:
                found.setdefault(match.group(1), {})[match.group(2)] = entry
        if not found:
            raise DatasetFolderError(
                f"No inD recording in {folder} (expected files named like 07_recordingMeta.csv, 07_tracksMeta.csv, 07_tracks.csv)."
            )
        sources = []
        for key in sorted(found):
            files = {kind: found[key].get(kind, folder / f"{key}_{kind}.csv") for kind in FILE_KINDS}
            background = folder / f"{key}_background.png"
            if background.is_file():
                files[BACKGROUND_KIND] = background
            sources.append(RecordingSource(dataset=self.name, key=key, folder=folder, files=files))
        return sources

    def read_meta(self, source: RecordingSource) -> RecordingMeta:
        """The recording's ``NN_recordingMeta.csv``, validated."""
        path = source.files["recordingMeta"]
        meta = _parse_recording_meta(path)
        if meta.recording_id != source.recording_id:
            raise DataFormatError(
                path, f"recordingId {meta.recording_id} does not match the file name (expected {source.recording_id})",
                column="recordingId", line=_FIRST_DATA_LINE,
            )  # fmt: skip
        return dataclasses.replace(meta, background_scale_down=self.background_scale_down)

    def map_path(self, folder: Path, location_id: int) -> Path:
        """The location's lanelet2 map under ``maps/`` in the data folder or beside it (a download's
        ``data/`` and ``maps/`` are siblings): a file ``location<L>.osm`` or ``<L>_*.osm``, or any
        ``.osm`` in a folder ``<L>_*``, with leading zeros allowed."""
        from intent_core.maps.lanelet_map import MapError

        folder = Path(folder)
        roots = [root for root in (folder / "maps", folder.parent / "maps") if root.is_dir()]
        number = rf"0*{location_id}"
        by_name = re.compile(rf"^(?:location{number}|{number}_.*)$", re.IGNORECASE)
        found = sorted({
            path for root in roots for path in root.rglob("*.osm")
            if by_name.match(path.stem) or re.match(rf"^{number}_", path.parent.name)
        })  # fmt: skip
        if len(found) == 1:
            return found[0]
        where = " or ".join(str(root) for root in roots) or f"{folder / 'maps'} or {folder.parent / 'maps'}"
        if not found:
            raise MapError(
                f"No lanelet2 map for location {location_id} in {where} (expected maps/lanelets/<NN>_<name>/location{location_id}.osm; or pass the map file)."
            )
        raise MapError(f"Several maps for location {location_id}: {', '.join(p.name for p in found)} (pass the one to use).")

    def load_map(self, folder: Path, location_id: int, map_file: Path | None = None) -> LaneletMap:
        """The location's map, projected to UTM in its zone and placed with a recording's
        ``xUtmOrigin``/``yUtmOrigin`` (every recording of a location shares them)."""
        from intent_core.maps.lanelet_map import MapError, MapProjection, load_lanelet_map

        meta = next((m for m in (self.read_meta(s) for s in self.find_recordings(folder)) if m.location_id == location_id), None)
        if meta is None:
            raise MapError(
                f"No recording of location {location_id} in {folder}: {self.title} maps are placed with a recording's xUtmOrigin/yUtmOrigin."
            )
        if not all(np.isfinite([meta.lat_location, meta.lon_location, meta.x_utm_origin, meta.y_utm_origin])):
            raise MapError(
                f"Recording {meta.recording_id:02d} has no latLocation/lonLocation/xUtmOrigin/yUtmOrigin: the map of location {location_id} cannot be placed."
            )
        projection = MapProjection(
            meta.lat_location, meta.lon_location, offset_origin=False, x_origin_m=meta.x_utm_origin, y_origin_m=meta.y_utm_origin
        )
        return load_lanelet_map(map_file or self.map_path(folder, location_id), projection)

    def load(self, source: RecordingSource, cache_dir: Path | None = None) -> Recording:
        """The whole recording, from the parse cache in ``cache_dir`` when it is fresh."""
        files = source.files
        meta_path, tracks_meta_path, tracks_path = (files[kind] for kind in FILE_KINDS)
        meta = self.read_meta(source)
        for kind in ("tracksMeta", "tracks"):
            if not files[kind].is_file():
                raise DataFormatError(files[kind], f"file not found in {source.folder} (expected it beside {meta_path.name})")

        def parse() -> ParsedTables:
            tracks_meta = _parse_tracks_meta(tracks_meta_path, meta, meta_path, self.class_map, self.title)
            return ParsedTables(_parse_tracks(tracks_path, meta, meta_path, tracks_meta, tracks_meta_path, self.class_map), tracks_meta)

        parsed = cached_parse(source, cache_dir, _CACHE_FORMAT_VERSION, parse)
        background, warnings = files.get(BACKGROUND_KIND), []
        if background is not None:
            problem = check_background(background)
            if problem is not None:
                background = None
                warnings.append(f"{files[BACKGROUND_KIND].name}: {problem}; the map is drawn without it.")
        return self.assemble(source, meta, parsed.tracks_meta, parsed.tracks, tracks_path, background, warnings)


def check_background(path: Path) -> str | None:
    """Why a background image cannot be used (empty, not a PNG, too large to open safely), or None.

    Only the header is read: the pixel count is known before a single pixel is decoded.
    """
    from PIL import Image, UnidentifiedImageError

    try:
        with path.open("rb") as handle:
            head = handle.read(len(_PNG_SIGNATURE))
        if not head:
            return "the file is empty (expected a PNG image)"
        if head != _PNG_SIGNATURE:
            return "not a PNG image"
        with Image.open(path) as image:
            width, height = image.size
    except Image.DecompressionBombError:
        return f"more than the {MAX_BACKGROUND_PIXELS:,} pixels a background may have (a decompression bomb)"
    except (OSError, UnidentifiedImageError, ValueError) as error:
        return f"not a readable PNG image ({error})"
    if width * height > MAX_BACKGROUND_PIXELS:
        return f"{width}×{height} pixels, more than the {MAX_BACKGROUND_PIXELS:,} pixels a background may have"
    return None
