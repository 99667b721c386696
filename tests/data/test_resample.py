"""Resampling in time: exact where the clocks agree, heading through 0/360 the short way."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from intent_core.data import load_recording
from intent_core.data.resample import resample_labels, resample_recording
from intent_core.model.inference import RecordingPredictor


def test_resampling_keeps_values_where_the_clocks_agree(small_dataset_dir: Path) -> None:
    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    slow = resample_recording(recording, 10.0)
    assert slow.meta.frame_rate_hz == 10.0 and slow.warnings[-1] == "Recorded at 25 Hz, resampled to the model's 10 Hz."
    # 25 Hz frame 5k and 10 Hz frame 2k are the same instant: the values must be the source's.
    source = recording.tracks.set_index(["trackId", "frame"])
    common = slow.tracks[slow.tracks["frame"] % 2 == 0]
    back = source.loc[list(zip(common["trackId"], common["frame"] * 5 // 2, strict=True))]
    for column in ("xCenter", "yCenter", "xVelocity", "lonAcceleration"):
        np.testing.assert_allclose(common[column].to_numpy(), back[column].to_numpy(), atol=1e-9)
    # Each track covers the 10 Hz frames inside its own time span, consecutively.
    meta = slow.tracks_meta.set_index("trackId")
    original = recording.tracks_meta.set_index("trackId").loc[meta.index]
    assert (meta["initialFrame"] == np.ceil(original["initialFrame"] * 10 / 25 - 1e-9)).all()
    assert (meta["finalFrame"] == np.floor(original["finalFrame"] * 10 / 25 + 1e-9)).all()
    assert (meta["numFrames"] == slow.tracks.groupby("trackId").size().loc[meta.index]).all()
    assert (slow.tracks.groupby("trackId")["frame"].diff().dropna() == 1).all()
    # The ids are carried, not interpolated.
    assert slow.tracks["recordingId"].dtype == recording.tracks["recordingId"].dtype and (slow.tracks["recordingId"] == 7).all()
    assert slow.tracks["trackId"].dtype == recording.tracks["trackId"].dtype
    # Up and down again returns the original values.
    again = resample_recording(resample_recording(recording, 50.0), 25.0)
    np.testing.assert_allclose(again.tracks["xCenter"].to_numpy(), recording.tracks["xCenter"].to_numpy(), atol=1e-9)


def test_heading_is_interpolated_through_north_the_short_way(small_dataset_dir: Path) -> None:
    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    track = recording.tracks[recording.tracks["trackId"] == recording.tracks["trackId"].iloc[0]].head(3).copy()
    track["heading"] = [358.0, 2.0, 6.0]  # frames 0, 1, 2 at 25 Hz
    meta = recording.tracks_meta[recording.tracks_meta["trackId"] == track["trackId"].iloc[0]].copy()
    meta[["initialFrame", "finalFrame", "numFrames"]] = [int(track["frame"].iloc[0]), int(track["frame"].iloc[-1]), 3]
    small = dataclasses.replace(recording, tracks=track.reset_index(drop=True), tracks_meta=meta.reset_index(drop=True))
    fast = resample_recording(small, 50.0)
    assert fast.tracks["heading"].round(6).tolist() == [358.0, 0.0, 2.0, 4.0, 6.0]


def test_event_frames_follow_the_rate() -> None:
    labels = pd.DataFrame(
        {"trackId": [1, 2], "eventFrame": pd.array([250, None], dtype="Int64"), "autoEventFrame": pd.array([251, 10], dtype="Int64")}
    )
    converted = resample_labels(labels, 25.0, 10.0)
    assert converted["eventFrame"].tolist() == [100, pd.NA] and converted["autoEventFrame"].tolist() == [100, 4]


def test_a_model_reads_a_recording_at_another_rate(small_dataset_dir: Path) -> None:
    from intent_core.model.checkpoint import IntentModel
    from intent_core.roadmap import Roadmap
    from intent_core.workspace import SHIPPED_MODELS_DIR

    model = IntentModel.load(SHIPPED_MODELS_DIR / "intent-base")
    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    roadmap = Roadmap.load(small_dataset_dir / "location_101.roadmap.json")
    predictor = RecordingPredictor(model, recording, roadmap=roadmap)
    slow_recording = resample_recording(recording, 10.0)
    slow = RecordingPredictor(model, slow_recording, roadmap=roadmap)
    assert slow.notes == ["Recorded at 10 Hz, resampled to the model's 25 Hz."] and predictor.notes == []
    # Frames in and out are the recording's own (10 Hz); the vehicles are the same ones.
    frame_25 = 250
    at_25 = predictor.frame_probabilities(frame_25).set_index("trackId")
    at_10 = slow.frame_probabilities(frame_25 * 10 // 25).set_index("trackId")
    assert set(at_10.index) <= set(at_25.index) and len(at_10) >= len(at_25) - 2
    shared = at_10.index.intersection(at_25.index)
    agree = (at_10.loc[shared].to_numpy().argmax(axis=1) == at_25.loc[shared].to_numpy().argmax(axis=1)).mean()
    assert agree >= 0.8, f"only {agree:.0%} of the vehicles get the same answer after 25 -> 10 -> 25 Hz"
    timeline = slow.track_timeline(int(shared[0]), stride_frames=2)
    assert timeline["frame"].is_monotonic_increasing and timeline["frame"].max() <= slow_recording.num_frames


@pytest.mark.parametrize("rate", [25.0])
def test_same_rate_is_the_same_object(small_dataset_dir: Path, rate: float) -> None:
    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    assert resample_recording(recording, rate) is recording
