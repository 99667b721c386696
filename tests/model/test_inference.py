"""The inference API: per-frame probabilities for every eligible vehicle, per-track timelines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from intent_core.data import load_recording
from intent_core.labelling.vfa import exclusion_reasons
from intent_core.model.checkpoint import IntentModel
from intent_core.model.inference import PROBABILITY_COLUMNS, RecordingPredictor
from intent_core.model.network import IntentLSTM, ModelConfig
from intent_core.model.settings import WindowConfig
from intent_core.model.windows import Standardiser
from tests.fakes.counting import count_batches


@pytest.fixture(scope="module")
def model() -> IntentModel:
    torch.manual_seed(0)
    window = WindowConfig()
    network = IntentLSTM(ModelConfig(input_size=len(window.columns), layers=2, units=16))
    network.eval()
    return IntentModel(network=network, window=window, standardiser=Standardiser((0.0,) * 11, (10.0,) * 11))


def test_frame_probabilities_cover_eligible_visible_vehicles(model: IntentModel, small_dataset_dir: Path) -> None:
    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    predictor = RecordingPredictor(model, recording)
    frame = 400
    result = predictor.frame_probabilities(frame)
    visible = recording.tracks.loc[recording.tracks["frame"] == frame, "trackId"]
    reasons = exclusion_reasons(recording.tracks, recording.tracks_meta)
    expected = sorted(t for t in visible if reasons[t] == "")
    assert sorted(result["trackId"]) == expected and len(expected) > 3
    np.testing.assert_allclose(result[list(PROBABILITY_COLUMNS)].sum(axis=1), 1.0, atol=1e-5)

    # The same probabilities as predicting the raw windows directly.
    raw = _last_windows(recording.tracks, result["trackId"], frame, list(model.window.columns), 20)
    np.testing.assert_allclose(result[list(PROBABILITY_COLUMNS)].to_numpy(), model.predict_raw(raw), atol=1e-5)
    assert predictor.frame_probabilities(10**6).empty


def _last_windows(tracks, track_ids, frame: int, columns: list[str], length: int) -> np.ndarray:
    """Each track's last ``length`` rows up to ``frame``, its first row repeated before a shorter
    history: built track by track from the whole table, apart from the predictor's row index."""
    windows = []
    for track_id in track_ids:
        rows = tracks[(tracks["trackId"] == track_id) & (tracks["frame"] <= frame)].tail(length)[columns].to_numpy(dtype=np.float32)
        windows.append(np.concatenate([np.repeat(rows[:1], length - len(rows), axis=0), rows]))
    return np.stack(windows)


@pytest.mark.parametrize("excluded_by_hand", [False, True])
def test_a_junction_model_reads_each_vehicles_inputs_as_from_the_whole_recording(excluded_by_hand: bool) -> None:
    """#31: the predictor builds the junction inputs of the eligible vehicles' rows only; their
    windows hold what the whole recording's junction columns give (parked cars and pedestrians,
    left out, never change another track's inputs, and nor do vehicles an annotator excluded:
    the traffic lines are the recording's, as Review's)."""
    from intent_core.labelling import label_recording
    from intent_core.model.junction import with_junction_columns
    from intent_core.roadmap import Roadmap
    from intent_core.workspace import SAMPLE_DATA_DIR, SHIPPED_MODELS_DIR

    model = IntentModel.load(SHIPPED_MODELS_DIR / "intent-base")
    assert model.window.needs_roadmap
    recording = load_recording(SAMPLE_DATA_DIR, 1, use_cache=False)
    roadmap = Roadmap.load(SAMPLE_DATA_DIR / "location_101.roadmap.json")
    excluded = label_recording(recording, roadmap).labels.set_index("trackId")["excluded"]
    assert (excluded != "").sum() >= 5, "parked cars or pedestrians to leave out"
    if excluded_by_hand:  # every other vehicle: the lines from the rest would move
        vehicles = excluded.index[excluded == ""]
        excluded = excluded.copy()
        excluded[vehicles[::2]] = "by hand"
    predictor = RecordingPredictor(model, recording, excluded, roadmap)
    assert len(predictor.recording.tracks) < len(recording.tracks)
    whole = with_junction_columns(recording, roadmap).tracks
    for frame in (600, 1800):
        result = predictor.frame_probabilities(frame)
        assert len(result) >= 3
        raw = _last_windows(whole, result["trackId"], frame, list(model.window.columns), model.window.window_frames)
        np.testing.assert_allclose(result[list(PROBABILITY_COLUMNS)].to_numpy(), model.predict_raw(raw), atol=1e-5)


def test_review_predictions_of_a_junction_model_are_those_of_the_whole_recordings_inputs(monkeypatch) -> None:
    """#31: Review builds the junction inputs in one pass over the rows of the tracks that give
    windows and of the traffic (its lines), never every row's (that peaked the server at 4 GB at
    4M rows); the windows are exactly the whole recording's."""
    from intent_core.labelling import label_recording
    from intent_core.model import junction
    from intent_core.model.inference import review_predictions
    from intent_core.model.junction import junction_columns, traffic_rows, with_junction_columns
    from intent_core.model.windows import build_windows, usable_labels
    from intent_core.roadmap import Roadmap
    from intent_core.workspace import SAMPLE_DATA_DIR, SHIPPED_MODELS_DIR

    model = IntentModel.load(SHIPPED_MODELS_DIR / "intent-base")
    recording = load_recording(SAMPLE_DATA_DIR, 1, use_cache=False)
    roadmap = Roadmap.load(SAMPLE_DATA_DIR / "location_101.roadmap.json")
    labels = label_recording(recording, roadmap).labels
    assert len(usable_labels(labels)) < len(labels), "tracks without windows to leave out"

    rows_computed: list[int] = []
    monkeypatch.setattr(
        junction,
        "junction_columns",
        lambda tracks, *args: rows_computed.append(len(tracks)) or junction_columns(tracks, *args),
    )
    result = review_predictions(model, recording, labels, roadmap)
    usable = recording.tracks["trackId"].isin(usable_labels(labels)["trackId"]).to_numpy()
    needed_rows = int((usable | traffic_rows(recording)).sum())
    assert rows_computed == [needed_rows] and needed_rows < len(recording.tracks)
    assert len(result.windows) and set(result.windows.track_id) <= set(recording.tracks["trackId"][usable])
    monkeypatch.undo()
    whole = build_windows(with_junction_columns(recording, roadmap), labels, model.window)
    assert len(result.windows) == len(whole) > 100
    np.testing.assert_array_equal(result.windows.features, whole.features)
    np.testing.assert_array_equal(result.windows.track_id, whole.track_id)
    np.testing.assert_array_equal(result.windows.end_frame, whole.end_frame)
    np.testing.assert_allclose(result.probabilities, model.predict_raw(whole.features), atol=1e-6)


def test_track_timeline(model: IntentModel, small_dataset_dir: Path) -> None:
    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    predictor = RecordingPredictor(model, recording)
    track_id = int(predictor.track_ids[0])
    frames = recording.tracks.loc[recording.tracks["trackId"] == track_id, "frame"]
    timeline = predictor.track_timeline(track_id, stride_frames=10)
    assert timeline["frame"].iloc[0] == frames.min() and timeline["frame"].iloc[-1] == frames.max()
    assert (np.diff(timeline["frame"].to_numpy())[:-1] == 10).all()
    np.testing.assert_allclose(timeline[list(PROBABILITY_COLUMNS)].sum(axis=1), 1.0, atol=1e-5)
    assert predictor.track_timeline(999_999).empty


def test_block_of_frames_equals_frame_by_frame(model: IntentModel, small_dataset_dir: Path) -> None:
    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    predictor = RecordingPredictor(model, recording)
    block = predictor.frames_probabilities(np.arange(400, 410))
    for frame in (400, 405, 409):
        single = predictor.frame_probabilities(frame)
        part = block[block["frame"] == frame].drop(columns="frame").reset_index(drop=True)
        np.testing.assert_allclose(part.to_numpy(dtype=float), single.to_numpy(dtype=float), atol=1e-5)


def test_frame_predictions_answer_like_the_predictor_and_compute_each_frame_once(model: IntentModel, small_dataset_dir: Path) -> None:
    from intent_core.model.inference import FramePredictions

    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    predictor = RecordingPredictor(model, recording)
    calls = count_batches(predictor)
    cache = FramePredictions(predictor, recording.num_frames)
    frames, tracks, probabilities = cache.window(np.array([400, 401, 424]))
    for frame in (400, 401, 424):
        expected = predictor.frame_probabilities(frame).reset_index(drop=True)
        assert tracks[frames == frame].tolist() == expected["trackId"].tolist()
        np.testing.assert_allclose(probabilities[frames == frame], expected[list(PROBABILITY_COLUMNS)].to_numpy(), atol=1e-5)
    calls.clear()
    cache.window(np.array([401, 424, 425]))  # an overlapping stretch: only the new frame is computed
    assert calls == [[425]]
    cache.window(np.array([400]), kept_frames=1)  # kept: the frames asked for last
    calls.clear()
    cache.window(np.array([401]))
    assert calls == [[401]], "a frame pushed out is computed again"


def test_frame_predictions_shared_by_two_sessions_compute_each_frame_once(model: IntentModel, small_dataset_dir: Path) -> None:
    """Two sessions (threads) asking for the same stretch at once: one computes it, the other
    waits and reads it (the app shares one FramePredictions between its sessions)."""
    import threading

    from intent_core.model.inference import FramePredictions

    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    predictor = RecordingPredictor(model, recording)
    second_asks = threading.Event()
    # The other session asks while this one computes.
    calls = count_batches(predictor, while_computing=lambda: second_asks.wait(timeout=5))
    cache = FramePredictions(predictor, recording.num_frames)
    results: dict[str, tuple] = {}

    def session(name: str) -> None:
        if name == "second":
            second_asks.set()
        results[name] = cache.window(np.array([400, 405, 410]))

    first = threading.Thread(target=session, args=("first",))
    first.start()
    while not calls:  # the first session is inside the model
        threading.Event().wait(0.001)
    second = threading.Thread(target=session, args=("second",))
    second.start()
    first.join(timeout=30)
    second.join(timeout=30)
    assert calls == [[400, 405, 410]], "computed once, not once per session"
    for part_first, part_second in zip(results["first"], results["second"], strict=True):
        np.testing.assert_array_equal(part_first, part_second)


def test_review_predictions_per_track_is_the_last_window(model: IntentModel, small_dataset_dir: Path) -> None:
    from intent_core.labelling import label_recording
    from intent_core.model.inference import review_predictions
    from intent_core.roadmap import Roadmap

    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    labels = label_recording(recording, Roadmap.load(small_dataset_dir / "location_101.roadmap.json")).labels
    result = review_predictions(model, recording, labels)
    assert len(result.windows) == len(result.probabilities) > 0
    track = int(result.per_track["trackId"].iloc[0])
    last = int(np.flatnonzero(result.windows.track_id == track)[np.argmax(result.windows.end_frame[result.windows.track_id == track])])
    assert result.per_track.set_index("trackId").loc[track, "confidence"] == pytest.approx(result.probabilities[last].max())


def test_with_the_roadmap_a_vehicle_past_its_exit_gets_no_prediction(model: IntentModel, small_dataset_dir: Path) -> None:
    from intent_core.labelling import label_recording
    from intent_core.roadmap import Roadmap

    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    roadmap = Roadmap.load(small_dataset_dir / "location_101.roadmap.json")
    labels = label_recording(recording, roadmap).labels.set_index("trackId")
    predictor = RecordingPredictor(model, recording, roadmap=roadmap)
    blind = RecordingPredictor(model, recording)
    # A track with an event: shown before its exit road, not from the frame after it occupies it alone.
    track = next(t for t in predictor.track_ids if labels.loc[t, "maneuver"] in ("left", "right") and labels.loc[t, "eventFrame"] > 0)
    event = int(labels.loc[track, "eventFrame"])
    frames = np.arange(event - 30, event + 30)
    shown = predictor.frames_probabilities(frames)
    shown_frames = shown.loc[shown["trackId"] == track, "frame"].to_numpy()
    assert shown_frames.min() == event - 30
    assert event - 5 <= shown_frames.max() < event + 1, (shown_frames.max(), event)
    everything = blind.frames_probabilities(frames)
    assert (everything["trackId"] == track).sum() == len(frames), "without a roadmap nothing is known to have happened"
    assert track not in set(predictor.frame_probabilities(event + 29)["trackId"])


def test_a_junction_model_without_a_roadmap_is_one_sentence(small_dataset_dir: Path) -> None:
    from intent_core.errors import IntentError
    from intent_core.model.features import ENCODING_JUNCTION

    window = WindowConfig(feature_set="junction", encoding=ENCODING_JUNCTION)
    size = len(window.input_names)
    network = IntentLSTM(ModelConfig(input_size=size, layers=1, units=4))
    junction_model = IntentModel(network=network, window=window, standardiser=Standardiser((0.0,) * size, (1.0,) * size))
    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    with pytest.raises(IntentError, match="reads the junction from the location's roadmap, and location 101 has none"):
        RecordingPredictor(junction_model, recording)
