"""The canonical recording tables every adapter delivers, with each column's type and unit.

The canonical columns are inD's (the paper's dataset): an adapter of another format converts its
files into them, and :meth:`~intent_core.data.adapter.DatasetAdapter.assemble` refuses tables that
lack one or hold it in the wrong type (:func:`conform_table`). inD's own files are read with the
same specs (:mod:`intent_core.data.ind`), since they are these tables.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Final, Literal

import numpy as np
import pyarrow as pa

from intent_core.errors import DataFormatError

if TYPE_CHECKING:
    import pandas as pd

ColumnKind = Literal["int", "float", "str"]

MAX_EXACT_INTEGER: Final[int] = 2**53
"""Largest integer a float64 holds exactly; ids and frames beyond it cannot be real."""


@dataclass(frozen=True)
class ColumnSpec:
    """One column of a recording table: its kind, its unit and whether every value must be present
    and finite. Adapters describe their own files' columns with it too (the reader,
    :mod:`intent_core.data.csvio`, checks a file against its specs)."""

    name: str
    kind: ColumnKind
    required_finite: bool = True
    single_precision: bool = False
    """A float kept as float32 (7 significant digits): half the memory, for quantities that a
    drone's tracker measures far less precisely than that (headings, sizes, velocities,
    accelerations). Positions stay float64."""
    unit: str = ""
    """The column's unit (``"m"``, ``"deg"``, ``"m/s"``; empty for ids and text)."""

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
    ColumnSpec("frame", "int", unit="frame"),
    ColumnSpec("trackLifetime", "int", unit="frames"),
    ColumnSpec("xCenter", "float", unit="m"),
    ColumnSpec("yCenter", "float", unit="m"),
    ColumnSpec("heading", "float", single_precision=True, unit="deg"),
    ColumnSpec("width", "float", single_precision=True, unit="m"),
    ColumnSpec("length", "float", single_precision=True, unit="m"),
    ColumnSpec("xVelocity", "float", single_precision=True, unit="m/s"),
    ColumnSpec("yVelocity", "float", single_precision=True, unit="m/s"),
    ColumnSpec("xAcceleration", "float", single_precision=True, unit="m/s^2"),
    ColumnSpec("yAcceleration", "float", single_precision=True, unit="m/s^2"),
    ColumnSpec("lonVelocity", "float", single_precision=True, unit="m/s"),
    ColumnSpec("latVelocity", "float", single_precision=True, unit="m/s"),
    ColumnSpec("lonAcceleration", "float", single_precision=True, unit="m/s^2"),
    ColumnSpec("latAcceleration", "float", single_precision=True, unit="m/s^2"),
)

TRACKS_META_COLUMNS: Final[tuple[ColumnSpec, ...]] = (
    ColumnSpec("recordingId", "int"),
    ColumnSpec("trackId", "int"),
    ColumnSpec("initialFrame", "int", unit="frame"),
    ColumnSpec("finalFrame", "int", unit="frame"),
    ColumnSpec("numFrames", "int", unit="frames"),
    ColumnSpec("width", "float", unit="m"),
    ColumnSpec("length", "float", unit="m"),
    ColumnSpec("class", "str"),
)

RECORDING_META_COLUMNS: Final[tuple[ColumnSpec, ...]] = (
    ColumnSpec("recordingId", "int"),
    ColumnSpec("locationId", "int"),
    ColumnSpec("frameRate", "float", unit="Hz"),
    ColumnSpec("speedLimit", "float", required_finite=False, unit="m/s"),
    ColumnSpec("weekday", "str", required_finite=False),
    ColumnSpec("startTime", "str", required_finite=False),
    ColumnSpec("duration", "float", required_finite=False, unit="s"),
    ColumnSpec("numTracks", "int", required_finite=False),
    ColumnSpec("numVehicles", "int", required_finite=False),
    ColumnSpec("numVRUs", "int", required_finite=False),
    ColumnSpec("latLocation", "float", required_finite=False, unit="deg"),
    ColumnSpec("lonLocation", "float", required_finite=False, unit="deg"),
    ColumnSpec("xUtmOrigin", "float", required_finite=False, unit="m"),
    ColumnSpec("yUtmOrigin", "float", required_finite=False, unit="m"),
    ColumnSpec("orthoPxToMeter", "float", unit="m/px"),
)


def _kind_of(values: pd.Series) -> str:
    """The canonical kind a column's dtype holds: ``int``, ``float``, ``str`` or ``other``."""
    dtype = values.dtype
    if dtype.kind in "iu":
        return "int"
    if dtype.kind == "f":
        return "float"
    if dtype.kind in "OSUT" or str(dtype) in ("string", "str"):
        return "str"
    return "other"


def conform_table(table: pd.DataFrame, specs: tuple[ColumnSpec, ...], where: Path, name: str) -> pd.DataFrame:
    """``table`` with every canonical column present and of its canonical type (ints as int64, floats
    at their width; other columns kept after them), or a DataFormatError naming ``where`` (the file
    the table came from), the column and what was expected.

    An adapter's conversion bug (a column missing, text or NaN in an id) is refused here, before
    labelling or training read it. Columns already of their type are not copied."""
    missing = [spec.name for spec in specs if spec.name not in table.columns]
    if missing:
        raise DataFormatError(where, f"the {name} table lacks the canonical column{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    changed: dict[str, np.ndarray] = {}
    for spec in specs:
        values = table[spec.name]
        kind = _kind_of(values)
        wanted = spec.arrow_type.to_pandas_dtype()
        if spec.kind == "str":
            if kind != "str":
                raise DataFormatError(where, f"the {name} table holds {values.dtype} values (expected text)", column=spec.name)
            continue
        if kind not in ("int", "float"):
            found = "text" if kind == "str" else f"{values.dtype} values"
            raise DataFormatError(where, f"the {name} table holds {found} (expected {spec.kind} numbers)", column=spec.name)
        array = values.to_numpy()
        if spec.kind == "int" and kind == "float" and not (np.isfinite(array).all() and (array == np.round(array)).all()):
            raise DataFormatError(where, f"the {name} table holds non-integer values (expected integers)", column=spec.name)
        if array.dtype != wanted:
            changed[spec.name] = array.astype(wanted)
    return table.assign(**changed) if changed else table
