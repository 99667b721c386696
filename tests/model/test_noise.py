"""A tracker's errors on an exact recording (#28): their size, what they leave alone, and that
training reads them while the labels stay the exact recording's."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from intent_core.data import load_recording
from intent_core.experiments.runs import DataSpec
from intent_core.model.noise import with_measurement_noise
from intent_core.model.settings import TrainConfig

KINEMATIC_COLUMNS = (
    "xCenter", "yCenter", "heading", "xVelocity", "yVelocity", "xAcceleration", "yAcceleration",
    "lonVelocity", "latVelocity", "lonAcceleration", "latAcceleration",
)  # fmt: skip


@pytest.fixture(scope="module")
def recording(sample_dir: Path):
    return load_recording(sample_dir, 1)


def _wrapped_deg(difference: np.ndarray) -> np.ndarray:
    return np.mod(difference + 180.0, 360.0) - 180.0


def test_level_zero_is_the_recording_itself(recording) -> None:
    assert with_measurement_noise(recording, 0.0, seed=3) is recording


def test_only_the_measured_columns_change(recording) -> None:
    measured = with_measurement_noise(recording, 1.0, seed=3).tracks
    exact = recording.tracks
    assert list(measured.columns) == list(exact.columns)
    assert measured.dtypes.equals(exact.dtypes)
    for name in exact.columns:
        if name in KINEMATIC_COLUMNS:
            assert not np.array_equal(measured[name].to_numpy(), exact[name].to_numpy()), name
        else:
            assert measured[name].equals(exact[name]), name


def test_the_same_seed_gives_the_same_errors_and_another_seed_others(recording) -> None:
    first = with_measurement_noise(recording, 1.0, seed=3).tracks
    again = with_measurement_noise(recording, 1.0, seed=3).tracks
    other = with_measurement_noise(recording, 1.0, seed=4).tracks
    assert first.equals(again)
    assert not first["xCenter"].equals(other["xCenter"])


def test_errors_at_one_level_have_a_trackers_size(recording) -> None:
    """Level 1 for every track: position error per axis sqrt(0.10^2 + 0.02^2) m (wander and white
    noise), heading error sqrt(1.5^2 + 0.5^2) degrees (a track's bias and white noise), velocity
    0.05 m/s per axis: the sizes the module states, measured here from the columns."""
    exact = recording.tracks
    measured = with_measurement_noise(recording, 1.0, seed=3, spread=False).tracks
    position_sd = np.std(measured["xCenter"].to_numpy() - exact["xCenter"].to_numpy())
    assert position_sd == pytest.approx(math.hypot(0.10, 0.02), rel=0.15)
    heading_sd = np.std(_wrapped_deg(measured["heading"].to_numpy(np.float64) - exact["heading"].to_numpy(np.float64)))
    assert heading_sd == pytest.approx(math.hypot(1.5, 0.5), rel=0.2)
    velocity_sd = np.std(measured["yVelocity"].to_numpy(np.float64) - exact["yVelocity"].to_numpy(np.float64))
    assert velocity_sd == pytest.approx(0.05, rel=0.1)
    # Twice the level, twice the errors.
    doubled = with_measurement_noise(recording, 2.0, seed=3, spread=False).tracks
    assert np.std(doubled["xCenter"].to_numpy() - exact["xCenter"].to_numpy()) == pytest.approx(2 * position_sd, rel=1e-6)


def test_along_and_across_components_follow_the_measured_heading(recording) -> None:
    """inD's lon/lat components are the world vector in the vehicle's heading: recomputed here
    from the measured columns, and across the heading a moving car now has tenths of a m/s."""
    exact = recording.tracks
    measured = with_measurement_noise(recording, 1.0, seed=3, spread=False).tracks
    heading = np.radians(measured["heading"].to_numpy(np.float64))
    vx, vy = measured["xVelocity"].to_numpy(np.float64), measured["yVelocity"].to_numpy(np.float64)
    np.testing.assert_allclose(measured["latVelocity"], -vx * np.sin(heading) + vy * np.cos(heading), atol=1e-5)
    np.testing.assert_allclose(measured["lonVelocity"], vx * np.cos(heading) + vy * np.sin(heading), atol=1e-4)
    moving = np.hypot(exact["xVelocity"], exact["yVelocity"]).to_numpy() > 5.0
    assert np.abs(exact["latVelocity"].to_numpy()[moving]).mean() < 0.01
    assert np.abs(measured["latVelocity"].to_numpy()[moving]).mean() > 0.05


def test_spread_levels_leave_some_tracks_nearly_exact(recording) -> None:
    """Each track its own level in [0, scale]: the tracks' own heading errors differ several-fold."""
    exact = recording.tracks
    measured = with_measurement_noise(recording, 1.0, seed=3).tracks
    error = np.abs(_wrapped_deg(measured["heading"].to_numpy(np.float64) - exact["heading"].to_numpy(np.float64)))
    per_track = exact.assign(error=error).groupby("trackId")["error"].mean()
    assert per_track.min() < 0.2 * per_track.median() < per_track.max()


def test_training_reads_measured_tracks_with_the_exact_labels(sample_dir: Path, tmp_path: Path) -> None:
    spec = DataSpec(sample_dir, label_source="auto", workspace=tmp_path / "workspace")
    [(exact, exact_labels)] = spec.labelled([1], junction=True)
    [_, (measured, labels)] = spec.training_labelled([1], 25.0, True, TrainConfig(measurement_noise=1.0, seed=3))
    assert labels.equals(exact_labels)
    # The junction columns are measured on the measured positions, not copied from the exact ones.
    offset = measured.tracks["jEntryAcrossLine"].to_numpy() - exact.tracks["jEntryAcrossLine"].to_numpy()
    assert 0.01 < np.nanstd(offset) < 0.5


def test_the_setting_round_trips_and_old_models_read_as_exact() -> None:
    config = TrainConfig(measurement_noise=1.0)
    assert TrainConfig.from_dict(config.to_dict()).measurement_noise == 1.0
    old = {key: value for key, value in TrainConfig().to_dict().items() if key != "measurement_noise"}
    assert TrainConfig.from_dict(old).measurement_noise == 0.0
    with pytest.raises(ValueError, match="measurement_noise"):
        TrainConfig(measurement_noise=-1.0)


def test_training_reads_each_recording_as_recorded_and_again_as_measured(sample_dir: Path, tmp_path: Path) -> None:
    spec = DataSpec(sample_dir, label_source="auto", workspace=tmp_path / "workspace")
    exact = spec.training_labelled([1, 4], 25.0, True, TrainConfig())
    both = spec.training_labelled([1, 4], 25.0, True, TrainConfig(measurement_noise=1.0, seed=3))
    assert [recording.recording_id for recording, _ in both] == [1, 4, 1, 4]
    for (recording, labels), (first, first_labels), (second, second_labels) in zip(exact, both[:2], both[2:], strict=True):
        assert first.tracks.equals(recording.tracks) and first_labels.equals(labels)
        assert second_labels.equals(labels) and not second.tracks["heading"].equals(recording.tracks["heading"])
