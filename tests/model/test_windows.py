"""Windows: shapes, the horizon rule, padding, splits, balancing and standardisation."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from intent_core.data import Recording, RecordingMeta
from intent_core.model.features import FEATURE_SETS, feature_columns
from intent_core.model.settings import WindowConfig
from intent_core.model.windows import Standardiser, build_windows, split_train_val, undersample_majority

FRAME_RATE_HZ = 25.0


def _meta() -> RecordingMeta:
    return RecordingMeta(1, 1, FRAME_RATE_HZ, 13.9, "monday", "8", 10.0, 0, 0, 0, 0.0, 0.0, 0.0, 0.0, 0.008)


def _recording(track_frames: dict[int, tuple[int, int]]) -> Recording:
    """Tracks with frames [first, last]; every feature column holds the frame number."""
    pieces = []
    for track_id, (first, last) in track_frames.items():
        frames = np.arange(first, last + 1)
        piece = pd.DataFrame({"trackId": track_id, "frame": frames})
        for column in FEATURE_SETS["13"]:
            piece[column] = frames.astype(float) + (100_000 * track_id if column == "xCenter" else 0)
        pieces.append(piece)
    tracks = pd.concat(pieces, ignore_index=True)
    meta = pd.DataFrame({"trackId": list(track_frames), "class": "car"})
    return Recording(meta=_meta(), tracks_meta=meta, tracks=tracks)


def _labels(rows: list[tuple[int, str, str, int | None]]) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=["trackId", "excluded", "maneuver", "eventFrame"]).astype({"eventFrame": "Int64"})


def test_feature_sets_are_nested_in_a_fixed_order() -> None:
    assert feature_columns("5") == ("xCenter", "yCenter", "heading", "xVelocity", "yVelocity")
    assert feature_columns(7)[5:] == ("xAcceleration", "yAcceleration")
    assert feature_columns("11")[7:] == ("lonVelocity", "latVelocity", "lonAcceleration", "latAcceleration")
    assert feature_columns("13")[-2:] == ("length", "width")
    with pytest.raises(ValueError, match="Unknown feature set '9'"):
        feature_columns("9")


def test_windows_shapes_stride_and_horizon() -> None:
    recording = _recording({1: (0, 199)})
    config = WindowConfig(feature_set="11", window_frames=20, stride_frames=12, horizon_s=2.0)
    windows = build_windows(recording, _labels([(1, "", "left", 150)]), config)
    # Last allowed end frame: 150 - 50 = 100; ends 19, 31, ..., 91 (every 12 from the first frame).
    np.testing.assert_array_equal(windows.end_frame, np.arange(19, 101, 12))
    assert windows.features.shape == (7, 20, 11)
    assert (windows.end_frame <= 150 - 50).all()
    np.testing.assert_allclose(windows.time_to_event_s, (150 - windows.end_frame) / FRAME_RATE_HZ)
    # The window holds frames end-19 .. end of this track (feature value = frame number).
    np.testing.assert_array_equal(windows.features[0, :, 1], np.arange(0, 20))
    assert (windows.label == 1).all() and (windows.padded_frames == 0).all()


def test_short_history_is_edge_padded_and_hopeless_tracks_give_nothing() -> None:
    recording = _recording({1: (100, 180), 2: (0, 200), 3: (0, 80)})
    labels = _labels(
        [
            (1, "", "right", 170),  # last end 120: only 21 frames of history -> one full window
            (2, "", "straight", 60),  # last end 10: 11 frames -> one padded window
            (3, "", "left", 30),  # last end -20: before the track -> none
        ]
    )
    windows = build_windows(recording, labels, WindowConfig(window_frames=25))
    by_track = {int(t): i for i, t in enumerate(windows.track_id)}
    assert set(by_track) == {1, 2}
    padded = by_track[2]
    assert windows.end_frame[padded] == 10 and windows.padded_frames[padded] == 14
    np.testing.assert_array_equal(windows.features[padded, :, 1], [0] * 15 + list(range(1, 11)))
    assert windows.padded_frames[by_track[1]] == 4


def test_excluded_unknown_and_eventless_tracks_give_no_windows() -> None:
    recording = _recording({1: (0, 300), 2: (0, 300), 3: (0, 300), 4: (0, 300)})
    labels = _labels([(1, "stationary", "", None), (2, "", "unknown", None), (3, "", "u_turn", 250), (4, "", "left", None)])
    windows = build_windows(recording, labels, WindowConfig())
    assert len(windows) == 0
    # Empty, but typed as a full set is: labels index the classes, ids stay integers.
    for name in ("label", "recording_id", "track_id", "end_frame", "padded_frames"):
        assert getattr(windows, name).dtype == np.int64, name
    assert windows.features.shape == (0, WindowConfig().window_frames, len(WindowConfig().columns))


def test_event_past_the_track_end_keeps_windows_inside_the_track() -> None:
    recording = _recording({1: (0, 100), 2: (101, 300)})
    windows = build_windows(recording, _labels([(1, "", "left", 400)]), WindowConfig(stride_frames=1))
    assert windows.end_frame.max() == 100
    assert (windows.features[:, :, 0] < 200_000).all(), "no row of track 2 leaks into track 1's windows"


def _toy_windows(tracks: int = 40, per_track: int = 6):
    recording = _recording({t: (0, 12 * per_track + 80) for t in range(1, tracks + 1)})
    maneuvers = ["straight", "straight", "left", "right"]
    labels = _labels([(t, "", maneuvers[t % 4], 12 * per_track + 70) for t in range(1, tracks + 1)])
    return build_windows(recording, labels, WindowConfig())


def test_split_by_track_never_shares_a_track() -> None:
    windows = _toy_windows()
    train, val = split_train_val(windows, 0.25, seed=3)
    assert set(windows.track_id[train]).isdisjoint(windows.track_id[val])
    assert len(train) + len(val) == len(windows)
    assert len(set(windows.track_id[val])) == 10
    leaky_train, leaky_val = split_train_val(windows, 0.25, seed=3, split="random-window")
    assert set(windows.track_id[leaky_train]) & set(windows.track_id[leaky_val]), "the paper's split leaks tracks"
    assert len(leaky_val) == round(0.25 * len(windows)) and not set(leaky_train) & set(leaky_val)
    assert sorted([*leaky_train, *leaky_val]) == list(range(len(windows)))
    with pytest.raises(ValueError) as unknown:
        split_train_val(windows, 0.25, seed=3, split="by-day")
    assert str(unknown.value) == "Unknown split 'by-day' (expected one of track, random-window)."


def test_undersampling_cuts_the_majority_to_the_runner_up() -> None:
    labels = np.array([0] * 50 + [1] * 20 + [2] * 12)
    kept = undersample_majority(labels, seed=1)
    assert np.bincount(labels[kept]).tolist() == [20, 20, 12]
    assert len(np.unique(kept)) == len(kept)


def test_standardiser_uses_only_what_it_is_fitted_on() -> None:
    rng = np.random.default_rng(0)
    train = rng.normal(5.0, 2.0, (100, 20, 3)).astype(np.float32)
    test = rng.normal(50.0, 9.0, (100, 20, 3)).astype(np.float32)
    standardiser = Standardiser.fit(train)
    np.testing.assert_allclose(standardiser.mean, train.reshape(-1, 3).mean(axis=0), rtol=1e-5)
    transformed = standardiser.transform(train)
    np.testing.assert_allclose(transformed.reshape(-1, 3).mean(axis=0), 0.0, atol=1e-4)
    assert standardiser.transform(test).mean() > 10, "test data is not re-centred on itself"
    assert Standardiser.from_dict(standardiser.to_dict()) == standardiser
    constant = Standardiser.fit(np.ones((4, 2, 1), dtype=np.float32))
    assert constant.std == (1.0,)


def test_quantile_normalisation_saturates_beyond_the_training_range() -> None:
    # Training values 0..100 (uniform, frame by frame): the quantile map is the identity scaled
    # to [0, 1], so 25 maps a quarter of the way up, and anything past 100 stays where 100 is.
    train = np.linspace(0.0, 100.0, 10_001, dtype=np.float32).reshape(-1, 1, 1)
    standardiser = Standardiser.fit(train, "quantile")
    assert standardiser.normalisation == "quantile" and len(standardiser.quantiles[0]) == 201
    mapped_sd = np.sqrt(1 / 12)  # a uniform on [0, 1]
    probe = np.array([0.0, 25.0, 50.0, 100.0, 1_000.0, -50.0], dtype=np.float32).reshape(-1, 1, 1)
    expected = (np.array([0.0, 0.25, 0.5, 1.0, 1.0, 0.0]) - 0.5) / mapped_sd
    np.testing.assert_allclose(standardiser.transform(probe).ravel(), expected, atol=1e-3)
    assert Standardiser.from_dict(standardiser.to_dict()) == standardiser
    # Standard normalisation of the same data grows without bound.
    assert Standardiser.fit(train).transform(probe).ravel()[4] > 20


@pytest.mark.parametrize("normalisation", ["standard", "quantile"])
def test_raw_columns_pass_the_standardiser_unchanged_and_the_others_do_not(normalisation: str) -> None:
    """#28: the exits' presence reaches the network as 0 or 1 (the exit mask reads it there)."""
    rng = np.random.default_rng(4)
    features = np.concatenate([rng.normal(3.0, 2.0, (40, 6, 2)), rng.integers(0, 2, (40, 6, 1)).astype(float)], axis=2)
    features[:, :, 2] = np.where(np.arange(40)[:, None] < 30, 1.0, features[:, :, 2])  # mostly present, as exits are
    standardiser = Standardiser.fit(features, normalisation, raw_columns=(2,))
    fresh = np.concatenate([rng.normal(3.0, 2.0, (5, 6, 2)), rng.integers(0, 2, (5, 6, 1)).astype(float)], axis=2)
    out = standardiser.transform(fresh)
    np.testing.assert_array_equal(out[:, :, 2], fresh[:, :, 2])
    assert np.abs(out[:, :, :2] - fresh[:, :, :2]).max() > 0.5, "the other columns are still standardised"
    again = Standardiser.from_dict(standardiser.to_dict())
    np.testing.assert_array_equal(again.transform(fresh)[:, :, 2], fresh[:, :, 2])


def test_quantile_normalisation_keeps_a_two_valued_feature_two_valued_and_orders_values() -> None:
    rng = np.random.default_rng(3)
    binary = (rng.random((400, 5, 1)) < 0.7).astype(np.float32)
    skewed = rng.exponential(10.0, (400, 5, 1)).astype(np.float32)
    standardiser = Standardiser.fit(np.concatenate([binary, skewed], axis=2), "quantile")
    mapped = standardiser.transform(np.concatenate([binary, skewed], axis=2))
    assert len(np.unique(mapped[..., 0])) == 2
    assert mapped[..., 0][binary[..., 0] == 1].min() > mapped[..., 0][binary[..., 0] == 0].max()
    order = np.argsort(skewed.ravel(), kind="stable")
    assert (np.diff(mapped[..., 1].ravel()[order]) >= -1e-6).all(), "the map is monotone"
    np.testing.assert_allclose(mapped.reshape(-1, 2).mean(axis=0), 0.0, atol=1e-4)
    np.testing.assert_allclose(mapped.reshape(-1, 2).std(axis=0), 1.0, atol=1e-3)
    constant = Standardiser.fit(np.ones((4, 2, 1), dtype=np.float32), "quantile")
    assert constant.transform(np.full((1, 1, 1), 7.0, dtype=np.float32)).ravel().tolist() == [0.0]


def test_input_bins_cut_each_quantile_level_into_piecewise_linear_steps() -> None:
    """#28: with ``bins`` B each feature's level u in [0, 1] also becomes B inputs min(max(B*u - b, 0), 1),
    centred to [-1, 1]. Training values 0..100 (uniform): the level of 30 is 0.3, so with 4 bins the
    first is full, the second 0.2 of the way, the last two off."""
    train = np.stack([np.linspace(0.0, 100.0, 10_001), np.linspace(-5.0, 5.0, 10_001)], axis=1).reshape(-1, 1, 2)
    standardiser = Standardiser.fit(train, "quantile", bins=4)
    probe = np.array([[30.0, -5.0], [100.0, 2.5], [250.0, 0.0]]).reshape(-1, 1, 2)
    out = standardiser.transform(probe)
    assert out.shape == (3, 1, 2 * (1 + 4))
    out = out.reshape(3, 10)
    levels = np.array([[0.3, 0.0], [1.0, 0.75], [1.0, 0.5]])
    np.testing.assert_allclose(out[:, :2], (levels - 0.5) / np.sqrt(1 / 12), atol=1e-3)  # the standardised features first
    steps = {0.3: [1, 0.2, 0, 0], 0.0: [0, 0, 0, 0], 1.0: [1, 1, 1, 1], 0.75: [1, 1, 1, 0], 0.5: [1, 1, 0, 0]}
    expected = np.array([steps[a] + steps[b] for a, b in levels.tolist()]) * 2 - 1
    np.testing.assert_allclose(out[:, 2:], expected, atol=1e-3)
    assert out.dtype == np.float32
    again = Standardiser.from_dict(standardiser.to_dict())
    assert again == standardiser and standardiser.to_dict()["bins"] == 4
    np.testing.assert_array_equal(again.transform(probe), standardiser.transform(probe))
    assert "bins" not in Standardiser.fit(train, "quantile").to_dict()
    with pytest.raises(ValueError, match="Input bins need the quantile normalisation"):
        Standardiser.fit(train, "standard", bins=4)
    quantiles = standardiser.to_dict()["quantiles"][:1]
    for bins in (33, -1, "4", True):
        with pytest.raises(ValueError, match="bins must be an integer from 0 to 32"):
            Standardiser.from_dict({"mean": [0.0], "std": [1.0], "quantiles": quantiles, "bins": bins})
    with pytest.raises(ValueError, match="need quantiles"):
        Standardiser.from_dict({"mean": [0.0], "std": [1.0], "bins": 4})


@pytest.mark.parametrize(
    ("quantiles", "message"),
    [
        ([[0.0, 2.0, 1.0]], "ascending"),
        ([[0.0, float("nan")]], "finite"),
        ([[0.0, 1.0], [0.0, 1.0]], "1 rows"),
        ([[0.0]], "2 to 1001"),
        ("nope", "list of lists"),
    ],
)
def test_standardiser_refuses_malformed_quantiles(quantiles: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Standardiser.from_dict({"mean": [0.0], "std": [1.0], "quantiles": quantiles})
    with pytest.raises(ValueError, match="Unknown normalisation"):
        Standardiser.fit(np.zeros((2, 2, 1)), "rank")


def test_window_config_validates_and_round_trips() -> None:
    config = WindowConfig(feature_set="7", window_frames=25, stride_frames=6, horizon_s=1.5)
    assert WindowConfig.from_dict(config.to_dict()) == config
    assert config.horizon_frames(25.0) == 38
    with pytest.raises(ValueError, match=r"window_frames must be between 1 and 250 \(10 s\), got 0"):
        WindowConfig(window_frames=0)
    # A config read from disk is bounded before anything is allocated (#32).
    with pytest.raises(ValueError, match="window_frames must be between 1 and 250"):
        WindowConfig(window_frames=251)
    assert WindowConfig(window_frames=100, frame_rate_hz=10.0).window_s == 10.0
    for bad, message in (
        ({"frame_rate_hz": 1e5}, "frame_rate_hz must be between 0.1 and 1000"),
        ({"frame_rate_hz": float("nan")}, "frame_rate_hz must be between"),
        ({"horizon_s": 1e308}, "horizon_s must be 0 to 10, got"),
        ({"horizon_s": float("nan")}, "horizon_s must be 0 to 10, got nan"),
        ({"stride_frames": 10**12}, "stride_frames must be between 1 and 250"),
    ):
        with pytest.raises(ValueError, match=message):
            WindowConfig(**bad)


def test_windows_in_seconds_follow_the_frame_rate() -> None:
    paper = WindowConfig()
    assert (paper.window_s, paper.stride_s, paper.frame_rate_hz) == (0.8, 0.48, 25.0)
    at_10 = paper.at_frame_rate(10.0)
    assert (at_10.window_frames, at_10.stride_frames, at_10.horizon_s) == (8, 5, 2.0)
    assert WindowConfig.from_dict(at_10.to_dict()) == at_10
    old = {"feature_set": "11", "window_frames": 20, "stride_frames": 12, "horizon_s": 2.0}
    assert WindowConfig.from_dict(old).frame_rate_hz == 25.0 and WindowConfig.from_dict(old).encoding == "raw"
    assert WindowConfig.from_seconds(1.0, 0.2, 1.5, 10.0, feature_set="5").window_frames == 10


def test_relative_encoding_by_hand() -> None:
    """A car heading north (90 degrees), moving 1 m per frame, drifting 0.5 m left over the window."""
    config = WindowConfig(feature_set="5", window_frames=3, encoding="relative")
    # columns: xCenter, yCenter, heading, xVelocity, yVelocity
    window = np.array([[[0.5, 0.0, 90.0, 0.0, 25.0], [0.25, 1.0, 90.0, 0.0, 25.0], [0.0, 2.0, 90.0, 0.0, 25.0]]], dtype=np.float32)
    encoded = config.encode(window)
    assert config.input_names == (
        "xCenter", "yCenter", "xVelocity", "yVelocity", "headingSin", "headingCos", "dLonToLast", "dLatToLast", "dHeadingToLast",
    )  # fmt: skip
    first = encoded[0, 0]
    np.testing.assert_allclose(first[:4], [0.5, 0.0, 0.0, 25.0])
    np.testing.assert_allclose(first[4:6], [1.0, 0.0], atol=1e-6)
    # 2 m behind the last position, and 0.5 m to its right (x grows east, the car faces north).
    np.testing.assert_allclose(first[6:9], [-2.0, -0.5, 0.0], atol=1e-6)
    np.testing.assert_allclose(encoded[0, -1, 6:9], [0.0, 0.0, 0.0], atol=1e-6)
    turning = window.copy()
    turning[0, :, 2] = [350.0, 0.0, 10.0]
    np.testing.assert_allclose(
        WindowConfig(feature_set="5", window_frames=3, encoding="relative").encode(turning)[0, 0, 8], -np.radians(20), atol=1e-6
    )


def test_fourier_position_features_by_hand() -> None:
    from intent_core.model.features import FOURIER_WAVELENGTHS_M

    config = WindowConfig(feature_set="5", window_frames=1, encoding="relative_fourier")
    window = np.array([[[3.0, 1.5, 0.0, 1.0, 0.0]]], dtype=np.float32)  # x = 3 m, y = 1.5 m
    encoded = dict(zip(config.input_names, config.encode(window)[0, 0], strict=True))
    assert FOURIER_WAVELENGTHS_M[0] == 3.0
    assert encoded["xSin3m"] == pytest.approx(0.0, abs=1e-5) and encoded["xCos3m"] == pytest.approx(1.0)
    assert encoded["ySin3m"] == pytest.approx(0.0, abs=1e-5) and encoded["yCos3m"] == pytest.approx(-1.0)
    assert encoded["xSin12m"] == pytest.approx(1.0) and encoded["yCos6m"] == pytest.approx(np.cos(np.pi / 2), abs=1e-6)
    assert len(config.input_names) == 5 - 1 + 5 + 4 * len(FOURIER_WAVELENGTHS_M)
