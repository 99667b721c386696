"""The CSV reader every adapter shares: typed pyarrow parsing, checked against column specs.

:func:`parse_file` reads one CSV against its :class:`~intent_core.data.schema.ColumnSpec` list and
returns it typed, or raises one DataFormatError naming the file, the column and the line. Every
check is vectorised over the rows; a row number is only searched for once a check has failed.
The helpers (``first_index``, ``refuse_first``, ``member``, ``line_of``) serve an adapter's own
cross-checks.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Final

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pa_csv

from intent_core.data.schema import MAX_EXACT_INTEGER, ColumnSpec
from intent_core.errors import DataFormatError
from intent_core.fileio import first_non_utf8_line

FIRST_DATA_LINE: Final[int] = 2
"""The file line of the first data row (line 1 is the header)."""


def line_of(row_index: int) -> int:
    """The file line of data row ``row_index`` (0-based)."""
    return row_index + FIRST_DATA_LINE


def _arrow_types(specs: tuple[ColumnSpec, ...]) -> dict[str, pa.DataType]:
    """The column types to parse with: each column's own (int64, float32 or float64, string)."""
    return {spec.name: spec.arrow_type for spec in specs}


def read_csv_table(path: Path, specs: tuple[ColumnSpec, ...] = ()) -> pa.Table:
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
        refuse_non_utf8(path)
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
        refuse_non_utf8(path)
        raise DataFormatError(path, "holds binary data (expected UTF-8 CSV text)")
    return table


def refuse_non_utf8(path: Path) -> None:
    """A DataFormatError naming the first line of ``path`` that is not UTF-8, if any."""
    line = first_non_utf8_line(path)
    if line is not None:
        raise DataFormatError(path, "bytes that are not UTF-8 text (expected UTF-8 CSV text)", line=line)


MAX_LOOKUP_ID: Final[int] = 50_000_000
"""Up to this id, membership is one table lookup per row (np.isin sorts all the rows instead)."""


def member(values: np.ndarray, allowed: np.ndarray) -> np.ndarray:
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


def first_index(mask: np.ndarray) -> int:
    """The first row where ``mask`` (shape (N,)) holds; call it only once ``mask.any()``."""
    return int(np.flatnonzero(mask)[0])


def refuse_first(path: Path, bad: np.ndarray, problem: Callable[[int], str], column: str) -> None:
    """Raise for the first row where ``bad`` holds: ``problem(row)`` is the sentence, with its line."""
    if bad.any():
        index = first_index(bad)
        raise DataFormatError(path, problem(index), column=column, line=line_of(index))


def _is_parsed(column: pa.ChunkedArray, spec: ColumnSpec) -> bool:
    """Whether the typed read already gave a numeric column its final type with every value present:
    then only its finiteness is left to check, after the one conversion to pandas."""
    return spec.kind != "str" and column.type == spec.arrow_type and column.null_count == 0


def check_finite(path: Path, values: np.ndarray, spec: ColumnSpec) -> None:
    """A DataFormatError naming the first NaN or infinite value of a column that must be finite."""
    if spec.required_finite and values.dtype.kind == "f":
        non_finite = ~np.isfinite(values)
        if non_finite.any():
            index = first_index(non_finite)
            found = "an empty or NaN value" if np.isnan(values[index]) else f"{values[index]}"
            raise DataFormatError(path, f"expected a finite number, found {found}", column=spec.name, line=line_of(index))


def coerce_column(path: Path, column: pa.ChunkedArray, spec: ColumnSpec) -> np.ndarray:
    """One column that the typed read could not give its final type (text, an untyped read, empty
    cells) as a numpy array of its kind, or a DataFormatError naming the first bad line."""
    if spec.kind == "str":
        values = column.cast(pa.string()).to_numpy(zero_copy_only=False)
        if spec.required_finite:
            missing = pd.isna(values) | (pd.Series(values, dtype=object).astype(str).str.strip() == "").to_numpy()
            if missing.any():
                raise DataFormatError(path, "empty value (expected text)", column=spec.name, line=line_of(first_index(missing)))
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
            index = first_index(bad)
            raise DataFormatError(
                path,
                f"expected a number, found {text.iloc[index]!r}",
                column=spec.name,
                line=line_of(index),
            )
        values = numbers.to_numpy(dtype=float)
    elif pa.types.is_null(column.type):
        values = np.full(len(column), np.nan)
    elif pa.types.is_integer(column.type) or pa.types.is_floating(column.type) or pa.types.is_boolean(column.type):
        values = column.to_numpy(zero_copy_only=False).astype(float)
    else:
        raise DataFormatError(path, f"expected numbers, found values of type {column.type}", column=spec.name)

    check_finite(path, values, spec)
    if spec.kind == "int":
        fractional = np.isfinite(values) & (values != np.round(values))
        if fractional.any():
            index = first_index(fractional)
            raise DataFormatError(path, f"expected an integer, found {values[index]}", column=spec.name, line=line_of(index))
        huge = np.isfinite(values) & (np.abs(values) > MAX_EXACT_INTEGER)
        if huge.any():
            index = first_index(huge)
            raise DataFormatError(
                path, f"integer {values[index]:.0f} is too large (at most {MAX_EXACT_INTEGER})", column=spec.name, line=line_of(index)
            )
        if spec.required_finite:
            return np.asarray(values.astype(np.int64))
    return np.asarray(values.astype(spec.arrow_type.to_pandas_dtype()) if spec.kind == "float" else values)


def parse_file(path: Path, specs: tuple[ColumnSpec, ...], format_name: str = "inD") -> pd.DataFrame:
    """Read a CSV, check its schema and return it typed, extra columns kept after the known ones."""
    table = read_csv_table(path, specs)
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
            values = coerce_column(path, column, spec)
            table = table.set_column(index, spec.name, pa.array(values, type=pa.string()) if values.dtype == object else pa.array(values))
    # The one copy of the data: one block per column (pandas wraps the arrays instead of copying
    # them into 2-D blocks), each arrow column freed as soon as it is converted.
    frame = table.to_pandas(split_blocks=True, self_destruct=True)
    del table
    for spec in specs:
        if spec.kind == "float":
            check_finite(path, frame[spec.name].to_numpy(), spec)
    return frame
