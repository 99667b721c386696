"""The browser player's data: stretches of frames, packed rows, predictions matched, events read."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from intent_core.data import load_recording
from intent_core.model.inference import RecordingPredictor
from intent_core.playback import PlaybackScene
from tests.fakes.counting import count_batches
from ui.player import MAX_TRAIL_S, WINDOW_AHEAD_S, pack_timeline, pack_window, read_event, review_loop_speed, window_frames, window_stride

FRAME_RATE_HZ = 25.0


def test_a_stretch_reaches_back_for_trails_and_ahead_by_the_speed() -> None:
    frames = window_frames(1000, 1.0, FRAME_RATE_HZ, 5000)
    assert frames[0] == 1000 - MAX_TRAIL_S * FRAME_RATE_HZ and frames[-1] == 1000 + WINDOW_AHEAD_S * FRAME_RATE_HZ
    assert np.all(np.diff(frames) == 1)
    fast = window_frames(1003, 4.0, FRAME_RATE_HZ, 5000)
    assert window_stride(4.0) == 4 and 1003 in fast, "the current frame is always there"
    regular = fast[fast != 1003]
    assert np.all(regular % 4 == 0), "aligned to the stride, so stretches share frames"
    assert 1003 + int(WINDOW_AHEAD_S * FRAME_RATE_HZ * 4) - 4 < fast[-1] <= 1003 + int(WINDOW_AHEAD_S * FRAME_RATE_HZ * 4)
    assert window_stride(0.5) == 1 and window_stride(8.0) == 8
    end = window_frames(4990, 1.0, FRAME_RATE_HZ, 5000)
    assert end[-1] == 4999 and window_frames(0, 1.0, FRAME_RATE_HZ, 5000)[0] == 0
    loop = window_frames(0, 1.0, FRAME_RATE_HZ, 5000, loop=(100, 400))
    assert loop[0] == 100 and loop[-1] == 400 and len(loop) == 301


def test_review_loops_take_about_six_seconds() -> None:
    assert review_loop_speed(0, 100, FRAME_RATE_HZ) == 1.0
    assert review_loop_speed(0, 300, FRAME_RATE_HZ) == 2.0
    assert review_loop_speed(0, 3000, FRAME_RATE_HZ) == 4.0


@pytest.fixture(scope="module")
def model():
    """A small untrained network: only the matching of its outputs to rows is under test."""
    import torch

    from intent_core.model.checkpoint import IntentModel
    from intent_core.model.network import IntentLSTM, ModelConfig
    from intent_core.model.settings import WindowConfig
    from intent_core.model.windows import Standardiser

    torch.manual_seed(0)
    window = WindowConfig()
    network = IntentLSTM(ModelConfig(input_size=len(window.columns), layers=2, units=16))
    network.eval()
    return IntentModel(network=network, window=window, standardiser=Standardiser((0.0,) * 11, (10.0,) * 11))


@pytest.fixture(scope="module")
def recording(small_dataset_dir: Path):
    return load_recording(small_dataset_dir, 7, use_cache=False)


def test_packed_rows_are_the_tracks_rows_of_each_frame(recording) -> None:
    scene = PlaybackScene(recording)
    frames = np.array([300, 301, 305])
    packed = pack_window(scene, frames)
    tracks = recording.tracks
    assert packed["frames"] == [300, 301, 305]
    for index, frame in enumerate(frames):
        rows = slice(packed["offsets"][index], packed["offsets"][index + 1])
        expected = tracks[tracks["frame"] == frame].sort_values("trackId")
        assert packed["track"][rows].tolist() == expected["trackId"].tolist()
        np.testing.assert_array_equal(packed["x"][rows], expected["xCenter"])  # float64: exact
        # The heading travels as float32: to 1e-4 degrees at these values.
        np.testing.assert_allclose(packed["heading"][rows], expected["heading"], atol=1e-4)
        names = [packed["types"][t] for t in packed["type"][rows]]
        meta = recording.tracks_meta.set_index("trackId")["class"]
        assert names == [str(meta[t]) for t in expected["trackId"]]
    assert set(packed["turn"]) == {-1}, "no predictions given"
    cars_only = pack_window(scene, frames, shown_classes=["car"])
    assert set(cars_only["types"]) <= {"car"} and len(cars_only["track"]) < len(packed["track"])


def test_hidden_excluded_agents_are_left_out(recording) -> None:
    excluded = recording.tracks_meta.set_index("trackId")["class"].map(lambda c: "pedestrian" if c == "pedestrian" else "")
    scene = PlaybackScene(recording, excluded=excluded)
    shown = pack_window(scene, np.array([300]), show_excluded=True)
    hidden = pack_window(scene, np.array([300]), show_excluded=False)
    pedestrians = sum(1 for t in shown["type"] if shown["types"][t] == "pedestrian")
    assert sum(shown["excluded"]) == pedestrians > 0
    assert len(hidden["track"]) == len(shown["track"]) - pedestrians and sum(hidden["excluded"]) == 0


def test_predictions_are_matched_to_their_rows(model, small_dataset_dir: Path, recording) -> None:
    from intent_core.model.inference import FramePredictions

    predictor = RecordingPredictor(model, recording)
    scene = PlaybackScene(recording)
    packed = pack_window(scene, np.array([400, 410]), predictions=FramePredictions(predictor, recording.num_frames))
    for index, frame in enumerate((400, 410)):
        expected = predictor.frame_probabilities(frame).set_index("trackId")
        for row in range(packed["offsets"][index], packed["offsets"][index + 1]):
            track = packed["track"][row]
            if track in expected.index:
                probabilities = expected.loc[track].to_numpy()
                assert packed["turn"][row] == int(np.argmax(probabilities))
                assert packed["confidence"][row] == pytest.approx(float(probabilities.max()), abs=0.006)
            else:
                assert packed["turn"][row] == -1
    assert any(turn >= 0 for turn in packed["turn"])


def test_timeline_packing_and_events() -> None:
    import pandas as pd

    timeline = pd.DataFrame({"frame": [0, 5], "p_straight": [0.1, 0.2], "p_left": [0.3, 0.3], "p_right": [0.6, 0.5]})
    packed = pack_timeline(timeline, track_id=4, event_frame=5, last_counted_frame=-45, truth="right")
    assert packed == {
        "track": 4,
        "frames": [0, 5],
        "p": [[0.1, 0.2], [0.3, 0.3], [0.6, 0.5]],
        "event": 5,
        "lastCounted": -45,
        "truth": "right",
    }
    assert pack_timeline(None, track_id=4, event_frame=None, last_counted_frame=None, truth=None)["frames"] == []
    event = read_event({"position": {"frame": 12, "playing": False, "speed": 2, "seq": 3}, "click": {"track": 7, "frame": 11}})
    assert (event.frame, event.playing, event.speed, event.seq, event.clicked_track, event.clicked_frame) == (12, False, 2.0, 3, 7, 11)
    for nothing in (None, {}, {"position": "x", "click": 5}, "junk"):
        empty = read_event(nothing)
        assert empty.frame is None and empty.clicked_track is None


def _counting_predictor(model, recording):
    """A predictor and the frames each of its batches asks the model for."""
    predictor = RecordingPredictor(model, recording)
    return predictor, count_batches(predictor)


def test_predictions_every_fifth_frame_are_held_and_the_shown_frame_is_exact(model, recording) -> None:
    from intent_core.model.inference import FramePredictions

    predictor, asked = _counting_predictor(model, recording)
    scene = PlaybackScene(recording)
    frames = np.arange(400, 410)
    packed = pack_window(scene, frames, predictions=FramePredictions(predictor, recording.num_frames), prediction_every=5, exact_frame=407)
    assert asked == [[400, 405, 407]], "the model runs on the grid and on the frame shown"
    at_400 = predictor.frame_probabilities(400).set_index("trackId")
    at_407 = predictor.frame_probabilities(407).set_index("trackId")
    for index, frame in enumerate(frames):
        expected = at_407 if frame >= 407 else (at_400 if frame < 405 else predictor.frame_probabilities(405).set_index("trackId"))
        for row in range(packed["offsets"][index], packed["offsets"][index + 1]):
            track = packed["track"][row]
            if track in expected.index:
                assert packed["turn"][row] == int(np.argmax(expected.loc[track].to_numpy())), (frame, track)


def test_a_prediction_budget_runs_the_shown_frame_then_ahead_and_holds_the_last(model, recording) -> None:
    from intent_core.model.inference import FramePredictions

    predictor, asked = _counting_predictor(model, recording)
    scene = PlaybackScene(recording)
    frames = np.arange(380, 430)
    per_frame = {int(f): len(scene.agents_at(int(f))) for f in frames}
    # Room for the shown frame and the next two grid frames ahead, not a third.
    budget = per_frame[407] + per_frame[410] + per_frame[415]
    assert per_frame[420] > 0 and per_frame[405] > 0
    packed = pack_window(
        scene,
        frames,
        predictions=FramePredictions(predictor, recording.num_frames),
        prediction_every=5,
        exact_frame=407,
        prediction_budget=budget,
    )
    assert asked == [[407, 410, 415]], "the frame shown, then ahead; nothing behind it"
    at_415 = predictor.frame_probabilities(415).set_index("trackId")
    for index, frame in enumerate(frames):
        rows = range(packed["offsets"][index], packed["offsets"][index + 1])
        if frame < 407:
            assert all(packed["turn"][row] == -1 for row in rows), frame
        elif frame >= 415:
            for row in rows:
                track = packed["track"][row]
                if track in at_415.index:
                    assert packed["turn"][row] == int(np.argmax(at_415.loc[track].to_numpy())), "held from frame 415"


def test_the_player_spec_gives_every_field_player_js_reads_and_no_other() -> None:
    """#30: the player's data contract is a dataclass; its JSON names are exactly the ``data.X``
    that player.js reads (read from the script itself)."""
    import re

    from ui.player import PLAYER_DIR, PlayerSpec, PlayerStart

    spec = PlayerSpec(
        player_id="01|1", extent_m=(0.0, 10.0, 0.0, 5.0), background=None, background_key="01|1|False", frame_rate_hz=25.0,
        num_frames=100, window={"frames": []}, trail_frames=50, show_ids=True, selected=3,
        start=PlayerStart(token=2, frame=40, playing=True, speed=4.0), keys="playback", speeds=(1.0, 2.0), max_height_share=0.5,
        loop=(10, 20),
    )  # fmt: skip
    data = spec.data()
    read = set(re.findall(r"\bdata\.([A-Za-z]+)", (PLAYER_DIR / "player.js").read_text()))
    assert set(data) == read
    assert data["start"] == {"token": 2, "frame": 40, "playing": True, "speed": 4.0} and data["loop"] == [10, 20]
    assert data["extent"] == [0.0, 10.0, 0.0, 5.0] and data["showStrip"] is True and data["timeline"] is None


def test_a_stretch_travels_as_typed_arrow_columns_player_js_reads(recording) -> None:
    """#31: the per-row columns leave the JSON and go as one Arrow table of typed columns (what
    Streamlit's own serialisation of the component's data makes of them, read back with pyarrow);
    the names are player.js's ROW_COLUMNS, and nothing is an int64 (JavaScript would get BigInts)."""
    import re

    import pyarrow as pa
    from streamlit.components.v2.bidi_component.serialization import serialize_mixed_data
    from streamlit.proto.BidiComponent_pb2 import BidiComponent

    from tests.fakes.app_pages import stretch_table
    from ui.player import PLAYER_DIR, ROW_COLUMNS, PlayerSpec, PlayerStart

    packed = pack_window(PlaybackScene(recording), np.array([300, 301, 305]))
    spec = PlayerSpec(
        player_id="07", extent_m=(0.0, 10.0, 0.0, 5.0), background=None, background_key="07", frame_rate_hz=25.0,
        num_frames=recording.num_frames, window=packed, trail_frames=50, show_ids=True, selected=None,
        start=PlayerStart(token=1, frame=300, playing=False, speed=1.0), keys="playback", speeds=(1.0,), max_height_share=0.5,
    )  # fmt: skip
    proto = BidiComponent()
    serialize_mixed_data(spec.data(), proto)
    sent = json.loads(proto.mixed.json)
    assert set(sent["window"]) == {"frames", "offsets", "types", "roads"}, "no per-row list left in the JSON"
    table = stretch_table(proto.mixed)
    assert sent["rows"] == {"__streamlit_arrow_ref__": next(iter(proto.mixed.arrow_blobs))}
    assert [name for name in table.column_names if not name.startswith("__")] == list(ROW_COLUMNS)
    for name, dtype in ROW_COLUMNS.items():
        assert table.schema.field(name).type == pa.from_numpy_dtype(np.dtype(dtype)), name
        np.testing.assert_array_equal(table.column(name).to_numpy(), packed[name])
    assert len(table) == packed["offsets"][-1] == len(recording.tracks[recording.tracks["frame"].isin([300, 301, 305])])
    script = (PLAYER_DIR / "player.js").read_text()
    (js_names,) = re.findall(r"const ROW_COLUMNS = \[([^\]]*)\]", script)
    assert re.findall(r'"(\w+)"', js_names) == list(ROW_COLUMNS)
