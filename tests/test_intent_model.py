"""The inference API: per-frame probabilities for every eligible vehicle, per-track timelines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from intent_core.data import load_recording
from intent_core.intent_model import PROBABILITY_COLUMNS, IntentModel
from intent_core.labelling.vfa import exclusion_reasons
from intent_core.model import IntentLSTM, ModelConfig
from intent_core.windows import Standardiser, WindowConfig, window_row_index


@pytest.fixture(scope="module")
def model() -> IntentModel:
    torch.manual_seed(0)
    window = WindowConfig()
    network = IntentLSTM(ModelConfig(input_size=len(window.columns), layers=2, units=16))
    network.eval()
    return IntentModel(network=network, window=window, standardiser=Standardiser((0.0,) * 11, (10.0,) * 11))


def test_frame_probabilities_cover_eligible_visible_vehicles(model: IntentModel, small_dataset_dir: Path) -> None:
    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    predictor = model.predictor(recording)
    frame = 400
    result = predictor.frame_probabilities(frame)
    visible = recording.tracks.loc[recording.tracks["frame"] == frame, "trackId"]
    reasons = exclusion_reasons(recording.tracks, recording.tracks_meta)
    expected = sorted(t for t in visible if reasons[t] == "")
    assert sorted(result["trackId"]) == expected and len(expected) > 3
    np.testing.assert_allclose(result[list(PROBABILITY_COLUMNS)].sum(axis=1), 1.0, atol=1e-5)

    # The same probabilities as predicting the raw windows directly.
    first = predictor.first_frames[predictor.visible_at(frame)]
    rows, _ = window_row_index(predictor.start_rows[predictor.visible_at(frame)], first, np.full(len(first), frame), 20)
    raw = recording.tracks[list(model.window.columns)].to_numpy(dtype=np.float32)[rows]
    np.testing.assert_allclose(result[list(PROBABILITY_COLUMNS)].to_numpy(), model.predict_raw(raw), atol=1e-5)
    assert predictor.frame_probabilities(10**6).empty


def test_track_timeline(model: IntentModel, small_dataset_dir: Path) -> None:
    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    predictor = model.predictor(recording)
    track_id = int(predictor.track_ids[0])
    frames = recording.tracks.loc[recording.tracks["trackId"] == track_id, "frame"]
    timeline = predictor.track_timeline(track_id, stride_frames=10)
    assert timeline["frame"].iloc[0] == frames.min() and timeline["frame"].iloc[-1] == frames.max()
    assert (np.diff(timeline["frame"].to_numpy())[:-1] == 10).all()
    np.testing.assert_allclose(timeline[list(PROBABILITY_COLUMNS)].sum(axis=1), 1.0, atol=1e-5)
    assert predictor.track_timeline(999_999).empty


def test_block_of_frames_equals_frame_by_frame(model: IntentModel, small_dataset_dir: Path) -> None:
    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    predictor = model.predictor(recording)
    block = predictor.frames_probabilities(np.arange(400, 410))
    for frame in (400, 405, 409):
        single = predictor.frame_probabilities(frame)
        part = block[block["frame"] == frame].drop(columns="frame").reset_index(drop=True)
        np.testing.assert_allclose(part.to_numpy(dtype=float), single.to_numpy(dtype=float), atol=1e-5)
