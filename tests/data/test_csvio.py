"""The shared CSV reader: specs checked, one sentence per fault, ids looked up fast."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from intent_core.data.csvio import MAX_LOOKUP_ID, member, parse_file
from intent_core.data.schema import ColumnSpec
from intent_core.errors import DataFormatError

SPECS = (ColumnSpec("id", "int"), ColumnSpec("speed", "float", single_precision=True, unit="m/s"), ColumnSpec("kind", "str"))


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scene.csv"
    path.write_text(text)
    return path


def test_id_membership_matches_numpy_isin() -> None:
    rng = np.random.default_rng(0)
    values = rng.integers(-5, 400, 5000)
    allowed = np.unique(rng.integers(0, 300, 80))
    np.testing.assert_array_equal(member(values, allowed), np.isin(values, allowed))
    huge = np.array([0, MAX_LOOKUP_ID + 10, 7])
    np.testing.assert_array_equal(member(np.array([7, MAX_LOOKUP_ID + 10, 3]), huge), [True, True, False])
    assert not member(values, np.array([], dtype=np.int64)).any()


def test_a_file_is_typed_by_its_specs_with_extra_columns_kept_after_them(tmp_path: Path) -> None:
    frame = parse_file(_write(tmp_path, "note,kind,speed,id\nx,car,1.5,3\ny,bus,2.25,4\n"), SPECS, "toy")
    assert list(frame.columns) == ["id", "speed", "kind", "note"]
    assert frame["id"].dtype == np.int64 and frame["speed"].dtype == np.float32
    assert frame["id"].tolist() == [3, 4] and frame["speed"].tolist() == [1.5, 2.25] and frame["kind"].tolist() == ["car", "bus"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("id,speed\n1,2\n", "scene.csv: missing column 'kind' (expected the toy columns id, speed, kind)"),
        ("id,speed,kind\n1,2,car\n2.5,3,car\n", "scene.csv, column 'id', line 3: expected an integer, found 2.5"),
        ("id,speed,kind\n1,fast,car\n", "scene.csv, column 'speed', line 2: expected a number, found 'fast'"),
        ("id,speed,kind\n1,,car\n", "scene.csv, column 'speed', line 2: expected a finite number, found an empty or NaN value"),
        ("id,speed,kind\n1,2,\n", "scene.csv, column 'kind', line 2: empty value (expected text)"),
        ("", "scene.csv: the file is empty (expected a header line and data rows)"),
    ],
)
def test_each_fault_is_one_sentence_naming_file_column_and_line(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(DataFormatError) as error:
        parse_file(_write(tmp_path, text), SPECS, "toy")
    assert str(error.value) == message
