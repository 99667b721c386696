"""Property-based fuzzing of the three loaders users feed files to: recordings, roadmaps, labels CSVs.

Random bytes, random cell edits and random JSON give either a valid result or one IntentError
sentence, never another exception. The example counts are fixed so CI time stays bounded.
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import tempfile
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from intent_core.data import load_recording
from intent_core.errors import IntentError
from intent_core.labelling import label_recording, read_labels_csv, write_labels_csv
from intent_core.labelling.labels_csv import check_labels_against_tracks, check_labels_identity
from intent_core.roadmap import Roadmap
from intent_core.sample import generate_recording, write_recording
from intent_core.sample.geometry import CROSSING_101
from intent_core.sample.render import write_background
from intent_core.store import LabelStore

FUZZ = settings(
    max_examples=int(os.environ.get("INTENT_FUZZ_EXAMPLES", "80")),
    derandomize="INTENT_FUZZ_EXAMPLES" not in os.environ,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=False,
)
TRICKY_CELLS = st.one_of(
    st.sampled_from(["", "nan", "NaN", "inf", "-inf", "1e309", "-1", "0", "1e12", "abc", "1.5", '"', "'", "=1+1", "\t", "3,4"]),
    st.integers(min_value=-(2**70), max_value=2**70).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=8),
)


def _edit_cells(text: str, edits: list[tuple[int, int, str]]) -> str:
    lines = text.split("\n")
    for line_pick, column_pick, value in edits:
        line = line_pick % len(lines)
        cells = lines[line].split(",")
        cells[column_pick % len(cells)] = value
        lines[line] = ",".join(cells)
    return "\n".join(lines)


def _one_sentence_or_valid(action) -> None:
    try:
        action()
    except IntentError as error:
        message = str(error)
        assert message and "\n" not in message.strip(), message


@functools.cache
def _recording_files() -> dict[str, bytes]:
    """One short generated recording (a module cache, not a fixture: hypothesis prints its arguments)."""
    recording = generate_recording(CROSSING_101, 7, duration_s=12.0)
    with tempfile.TemporaryDirectory() as folder:
        write_recording(recording, Path(folder), "07")
        write_background(CROSSING_101, Path(folder) / "07_background.png")
        return {path.name: path.read_bytes() for path in Path(folder).glob("07_*")}


@pytest.mark.slow
@FUZZ
@given(
    kind=st.sampled_from(["recordingMeta", "tracksMeta", "tracks"]),
    edits=st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 20), TRICKY_CELLS), min_size=1, max_size=4),
)
def test_recording_loader_with_random_cell_edits(kind: str, edits) -> None:
    with tempfile.TemporaryDirectory() as folder:
        for name, content in _recording_files().items():
            Path(folder, name).write_bytes(content)
        path = Path(folder, f"07_{kind}.csv")
        path.write_text(_edit_cells(path.read_text(), edits))
        _one_sentence_or_valid(lambda: load_recording(folder, 7, use_cache=False))


@FUZZ
@given(kind=st.sampled_from(["recordingMeta", "tracksMeta", "tracks", "background"]), content=st.binary(max_size=300))
def test_recording_loader_with_random_bytes(kind: str, content: bytes) -> None:
    with tempfile.TemporaryDirectory() as folder:
        for name, original in _recording_files().items():
            Path(folder, name).write_bytes(original)
        Path(folder, f"07_{kind}.{'png' if kind == 'background' else 'csv'}").write_bytes(content)

        def load() -> None:
            recording = load_recording(folder, 7, use_cache=False)
            _ = recording.background_image

        _one_sentence_or_valid(load)


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True) | st.text(max_size=6),
    lambda children: st.lists(children, max_size=5) | st.dictionaries(st.text(max_size=6), children, max_size=5),
    max_leaves=30,
)


@FUZZ
@given(
    road_key=st.sampled_from(["id", "polygon", "heading", "extra"]),
    value=JSON_VALUES,
    top_key=st.sampled_from(["format", "locationId", "roads", "transitions", "other"]),
    top_value=JSON_VALUES,
    change_top=st.booleans(),
)
def test_roadmap_loader_with_random_json(road_key: str, value, top_key: str, top_value, change_top: bool) -> None:
    data = CROSSING_101.roadmap().to_dict()
    if change_top:
        data[top_key] = top_value
    else:
        data["roads"][0][road_key] = value
    _one_sentence_or_valid(lambda: Roadmap.loads(json.dumps(data, allow_nan=True), source="fuzz.json"))


@FUZZ
@given(content=st.binary(max_size=400))
def test_roadmap_loader_with_random_bytes(content: bytes) -> None:
    _one_sentence_or_valid(lambda: Roadmap.loads(content, source="fuzz.json"))


@functools.cache
def _exported_labels() -> tuple[str, pd.DataFrame]:
    with tempfile.TemporaryDirectory() as folder:
        for name, content in _recording_files().items():
            Path(folder, name).write_bytes(content)
        recording = load_recording(folder, 7, use_cache=False)
        labels = label_recording(recording, CROSSING_101.roadmap()).labels
        path = Path(folder, "labels.csv")
        write_labels_csv(labels, path)
        tracks = recording.tracks_meta[["recordingId", "trackId", "initialFrame", "finalFrame"]]
        return path.read_bytes().decode(), tracks


@FUZZ
@given(edits=st.lists(st.tuples(st.integers(0, 500), st.integers(0, 15), TRICKY_CELLS), min_size=1, max_size=4))
def test_labels_import_with_random_cell_edits(edits) -> None:
    """Every cell, the recording's names (dataset, recordingName) included: one sentence or taken."""
    text, tracks = _exported_labels()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder, "labels.csv")
        path.write_text(_edit_cells(text.replace("\r\n", "\n"), edits))
        store = LabelStore(Path(folder, "labels.sqlite"))

        def import_() -> None:
            labels = read_labels_csv(path)
            check_labels_against_tracks(labels, path, tracks, "the recording")
            check_labels_identity(labels, path, {7: ("ind", "07")}, "the recording")
            store.import_csv(labels)

        _one_sentence_or_valid(import_)
        shutil.rmtree(folder, ignore_errors=True)


@FUZZ
@given(content=st.binary(max_size=400))
def test_labels_import_with_random_bytes(content: bytes) -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder, "labels.csv")
        path.write_bytes(content)
        _one_sentence_or_valid(lambda: read_labels_csv(path))


@functools.cache
def _model_files() -> dict[str, bytes]:
    """A tiny saved model's config and weights (a module cache, as the recording's)."""
    import torch

    from intent_core.model.checkpoint import IntentModel
    from intent_core.model.network import IntentLSTM, ModelConfig
    from intent_core.model.settings import TrainConfig, WindowConfig
    from intent_core.model.windows import Standardiser

    torch.manual_seed(0)
    network = IntentLSTM(ModelConfig(input_size=5, layers=1, units=4))
    model = IntentModel(
        network=network, window=WindowConfig(feature_set="5"), standardiser=Standardiser((0.0,) * 5, (1.0,) * 5), training=TrainConfig()
    )
    with tempfile.TemporaryDirectory() as folder:
        model.save(Path(folder) / "m")
        return {path.name: path.read_bytes() for path in (Path(folder) / "m").iterdir() if path.is_file()}


MODEL_NUMBERS = st.one_of(
    st.sampled_from([0, 1, -1, 20, 251, 10**6, 10**12, 1e308, -1e308, 0.5, 2**63, 10**400]),
    st.integers(min_value=-(2**40), max_value=2**40),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=4),
    st.none(),
)


@FUZZ
@given(
    edits=st.lists(
        st.tuples(
            st.sampled_from(
                [
                    ("window", "window_frames"),
                    ("window", "stride_frames"),
                    ("window", "frame_rate_hz"),
                    ("window", "horizon_s"),
                    ("architecture", "num_classes"),
                    ("architecture", "units"),
                    ("architecture", "layers"),
                    ("architecture", "input_size"),
                    ("architecture", "dropout"),
                    (None, "ensemble_members"),
                ]
            ),
            st.one_of(MODEL_NUMBERS, st.lists(st.sampled_from(["members/1", "members/..", "../m", "members/../../x", 3]), max_size=3)),
        ),
        min_size=1,
        max_size=3,
    )
)
def test_model_loader_with_random_config_values(edits) -> None:
    """#32: any value in a model's config loads the model or is one sentence, and quickly: a
    million-frame window once allocated gigabytes before failing."""
    import time

    from intent_core.model.checkpoint import IntentModel

    with tempfile.TemporaryDirectory() as folder:
        model_dir = Path(folder, "m")
        model_dir.mkdir()
        for name, content in _model_files().items():
            (model_dir / name).write_bytes(content)
        config = json.loads((model_dir / "config.json").read_text())
        for (part, key), value in edits:
            (config if part is None else config[part])[key] = value
        (model_dir / "config.json").write_text(json.dumps(config, default=str))
        started = time.perf_counter()
        _one_sentence_or_valid(lambda: IntentModel.load(model_dir))
        assert time.perf_counter() - started < 5, f"{edits} took {time.perf_counter() - started:.1f} s"


@FUZZ
@given(content=st.binary(max_size=2048), keep_header=st.booleans())
def test_label_store_with_random_bytes(content: bytes, keep_header: bool) -> None:
    """#32: a truncated or random-bytes labels.sqlite is one sentence on open and on every read."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder, "labels.sqlite")
        path.write_bytes((b"SQLite format 3\x00" if keep_header else b"") + content)

        def open_and_read() -> None:
            store = LabelStore(path)
            store.table()
            store.annotators()

        _one_sentence_or_valid(open_and_read)
