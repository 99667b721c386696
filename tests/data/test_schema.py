"""The canonical tables: every column of its type, enforced where an adapter assembles a recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from intent_core.data.schema import TRACKS_COLUMNS, TRACKS_META_COLUMNS, conform_table
from intent_core.errors import DataFormatError

WHERE = Path("scene_07.csv")


def _tracks(rows: int = 3) -> pd.DataFrame:
    return pd.DataFrame({spec.name: np.arange(rows, dtype=np.int64 if spec.kind == "int" else np.float64) for spec in TRACKS_COLUMNS})


def test_columns_come_out_in_their_canonical_types_and_the_rest_is_kept() -> None:
    table = _tracks().assign(frame=[0.0, 1.0, 2.0], extra=["a", "b", "c"])
    conformed = conform_table(table, TRACKS_COLUMNS, WHERE, "tracks")
    assert conformed["frame"].dtype == np.int64 and conformed["frame"].tolist() == [0, 1, 2]
    assert conformed["heading"].dtype == np.float32 and conformed["xCenter"].dtype == np.float64  # positions keep float64
    assert conformed["extra"].tolist() == ["a", "b", "c"]


def test_a_table_already_canonical_is_not_copied() -> None:
    table = conform_table(_tracks(), TRACKS_COLUMNS, WHERE, "tracks")
    assert conform_table(table, TRACKS_COLUMNS, WHERE, "tracks") is table


def test_every_canonical_column_has_a_unit_where_it_is_a_quantity() -> None:
    units = {spec.name: spec.unit for spec in TRACKS_COLUMNS}
    assert units["xCenter"] == "m" and units["heading"] == "deg" and units["xVelocity"] == "m/s" and units["trackId"] == ""
    assert all(spec.unit for spec in TRACKS_COLUMNS if spec.kind == "float")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda t: t.drop(columns=["heading", "frame"]), "scene_07.csv: the tracks table lacks the canonical columns frame, heading"),
        (
            lambda t: t.assign(trackId=[1.0, 1.5, 2.0]),
            "scene_07.csv, column 'trackId': the tracks table holds non-integer values (expected integers)",
        ),
        (
            lambda t: t.assign(trackId=[1.0, np.nan, 2.0]),
            "scene_07.csv, column 'trackId': the tracks table holds non-integer values (expected integers)",
        ),
        (
            lambda t: t.assign(xCenter=["a", "b", "c"]),
            "scene_07.csv, column 'xCenter': the tracks table holds text (expected float numbers)",
        ),
    ],
)
def test_a_table_off_the_schema_is_one_sentence(change, message: str) -> None:
    with pytest.raises(DataFormatError) as error:
        conform_table(change(_tracks()), TRACKS_COLUMNS, WHERE, "tracks")
    assert str(error.value) == message


def test_tracks_meta_needs_its_class_as_text() -> None:
    meta = pd.DataFrame({spec.name: [1] for spec in TRACKS_META_COLUMNS}).assign(width=[1.0], length=[2.0])
    with pytest.raises(DataFormatError, match="column 'class': the tracksMeta table holds int64 values"):
        conform_table(meta, TRACKS_META_COLUMNS, WHERE, "tracksMeta")
