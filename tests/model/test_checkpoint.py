"""Saved models: the round trip, and every broken, hostile or inconsistent folder refused in one sentence."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from intent_core.model.checkpoint import IntentModel, ModelFileError
from intent_core.model.network import IntentLSTM, ModelConfig
from intent_core.model.settings import TrainConfig, WindowConfig
from intent_core.model.windows import Standardiser


def _saved_model(folder: Path) -> IntentModel:
    torch.manual_seed(0)
    window = WindowConfig(feature_set="5")
    network = IntentLSTM(ModelConfig(input_size=5, layers=2, units=8))
    network.eval()
    model = IntentModel(network=network, window=window, standardiser=Standardiser((0.0,) * 5, (1.0,) * 5), training=TrainConfig())
    model.save(folder, metrics={"test": {"accuracy": 0.5}})
    return model


def test_a_quantile_normalised_model_round_trips_and_predicts_the_same(tmp_path: Path) -> None:
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    train = rng.exponential(5.0, size=(50, 20, 5)).astype(np.float32)
    network = IntentLSTM(ModelConfig(input_size=5, layers=1, units=8)).eval()
    standardiser = Standardiser.fit(train, "quantile")
    model = IntentModel(network=network, window=WindowConfig(feature_set="5"), standardiser=standardiser, training=TrainConfig())
    model.save(tmp_path / "m")
    loaded = IntentModel.load(tmp_path / "m")
    assert loaded.standardiser == standardiser and loaded.standardiser.normalisation == "quantile"
    windows = rng.exponential(50.0, size=(6, 20, 5)).astype(np.float32)  # mostly beyond the training range
    np.testing.assert_allclose(loaded.predict_raw(windows), model.predict_raw(windows), atol=1e-6)


def test_a_model_with_binned_inputs_round_trips_and_a_mismatch_of_its_bins_is_refused(tmp_path: Path) -> None:
    """#28: the bins live in the normalisation (cut from its quantiles) and in the architecture (its
    input size); a config whose two disagree is refused in one sentence."""
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    train = rng.exponential(5.0, size=(50, 20, 5)).astype(np.float32)
    network = IntentLSTM(ModelConfig(input_size=5 * 4, layers=1, units=8, input_bins=3)).eval()
    standardiser = Standardiser.fit(train, "quantile", bins=3)
    model = IntentModel(network=network, window=WindowConfig(feature_set="5"), standardiser=standardiser, training=TrainConfig())
    model.save(tmp_path / "m")
    loaded = IntentModel.load(tmp_path / "m")
    assert loaded.standardiser.bins == 3 and loaded.architecture.input_bins == 3
    windows = rng.exponential(8.0, size=(6, 20, 5)).astype(np.float32)
    np.testing.assert_allclose(loaded.predict_raw(windows), model.predict_raw(windows), atol=1e-6)
    config = json.loads((tmp_path / "m" / "config.json").read_text())
    config["normalisation"]["bins"] = 2
    (tmp_path / "m" / "config.json").write_text(json.dumps(config))
    with pytest.raises(
        ModelFileError, match=r"inconsistent: 5 inputs, 5 normalisation values with 2 bins each, input size 20 with 3 bins\."
    ):
        IntentModel.load(tmp_path / "m")


def test_an_exit_masked_model_round_trips_and_masks_the_same(tmp_path: Path) -> None:
    """#28: the transfer preset's network with ``--exit-mask`` (its exits unstandardised, masking its
    head) saved and loaded."""
    from intent_core.model.presets import PRESETS

    settings = PRESETS["transfer"].settings
    window = settings.window.at_frame_rate(25.0)
    names = window.input_names
    config = ModelConfig.of(settings.architecture.with_values(exit_mask=True), names)
    assert len(config.mask_inputs) == 3
    torch.manual_seed(0)
    rng = np.random.default_rng(1)
    raw = rng.normal(0.0, 3.0, size=(40, window.window_frames, len(window.columns))).astype(np.float32)
    for index in config.mask_inputs:  # the encoded junction columns keep their names and places
        raw[:, :, window.columns.index(names[index])] = rng.integers(0, 2, size=(40, 1))
    standardiser = Standardiser.fit(window.encode(raw), "quantile", raw_columns=config.mask_inputs, bins=config.input_bins)
    model = IntentModel(network=IntentLSTM(config).eval(), window=window, standardiser=standardiser, training=settings.training)
    model.save(tmp_path / "m")
    loaded = IntentModel.load(tmp_path / "m")
    assert loaded.network.config == config
    probabilities = loaded.predict_raw(raw)
    np.testing.assert_allclose(probabilities, model.predict_raw(raw), atol=1e-6)
    absent = np.stack([raw[:, -1, window.columns.index(names[index])] == 0 for index in config.mask_inputs], axis=1)
    absent &= ~absent.all(axis=1, keepdims=True)  # with no exit at all, nothing to prefer
    assert absent.any() and probabilities[absent].max() < 0.01
    # The model's trees know nothing of the exits: the mask applies to their share too.
    from intent_core.model.fitted_baselines import FittedTrees
    from intent_core.model.windows import WindowSet

    encoded = window.encode(raw)
    count = len(raw)
    windows = WindowSet(
        features=encoded, label=np.arange(count) % 3, recording_id=np.ones(count, dtype=np.int64), track_id=np.arange(count),
        end_frame=np.arange(count), time_to_event_s=np.zeros(count), padded_frames=np.zeros(count, dtype=np.int64),
        columns=window.input_names,
    )  # fmt: skip
    trees = FittedTrees.fit(windows, seed=0)
    with_trees = IntentModel(loaded.network, window, standardiser, training=settings.training, trees=trees)
    weight = with_trees.trees_weight
    assert weight > 0
    blended = with_trees.predict_raw(raw)
    assert not np.allclose(blended, probabilities, atol=1e-3), "the trees take part"
    # Each maneuver without its exit loses e^-8 of the trees' odds, as it does of the network's.
    no_exit = np.stack([raw[:, -1, window.columns.index(names[index])] == 0 for index in config.mask_inputs], axis=1)
    masked = trees.predict_proba(encoded) * np.exp(-8.0 * no_exit)
    masked /= masked.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(blended, (1 - weight) * probabilities + weight * masked, atol=1e-6)


def test_predictions_in_chunks_are_the_predictions_at_once(tmp_path: Path, monkeypatch) -> None:
    """#31: a whole recording's windows are prepared and run a chunk at a time (the copies of 178k
    windows peaked at 3.4 GB); every window's probabilities are the same as in one go, members too."""
    from intent_core.model import checkpoint

    model = _saved_model(tmp_path / "m")
    model = IntentModel(network=model.network, window=model.window, standardiser=model.standardiser, members=[_saved_model(tmp_path / "n")])
    windows = np.random.default_rng(2).normal(size=(23, model.window.window_frames, 5)).astype(np.float32)
    at_once = model.predict_raw(windows)
    monkeypatch.setattr(checkpoint, "PREDICT_CHUNK_WINDOWS", 4)
    np.testing.assert_allclose(model.predict_raw(windows), at_once, atol=1e-6)
    assert model.predict_raw(windows[:0]).shape == (0, 3)
    # A wide input gets fewer windows a chunk: 3 windows of 20 frames x 5 inputs in float32 are 1,200 bytes.
    monkeypatch.setattr(checkpoint, "PREDICT_CHUNK_WINDOWS", 1024)
    monkeypatch.setattr(checkpoint, "PREDICT_CHUNK_BYTES", 1_300)
    assert (model.window.window_frames, model.architecture.input_size, model.chunk_windows) == (20, 5, 3)
    calls = []
    original = WindowConfig.encode
    monkeypatch.setattr(WindowConfig, "encode", lambda self, features: calls.append(len(features)) or original(self, features))
    np.testing.assert_allclose(model.predict_raw(windows), at_once, atol=1e-6)
    assert calls == [3] * 7 + [2]


def test_the_shipped_models_chunks_keep_its_inputs_near_the_bound() -> None:
    """The transfer preset's 99 inputs (11 with 8 bins each) over 40 frames: 264 windows a chunk, not 1,024."""
    from intent_core.workspace import SHIPPED_MODELS_DIR

    model = IntentModel.load(SHIPPED_MODELS_DIR / "intent-base")
    assert (model.window.window_frames, model.architecture.input_size, model.chunk_windows) == (40, 99, 4 * 1024 * 1024 // (4 * 40 * 99))


def test_an_ensemble_encodes_its_windows_once_and_averages_its_members(tmp_path: Path, monkeypatch) -> None:
    """#31: the members share the window's encoding (built once per chunk), each standardises it with
    its own statistics, and the ensemble's probabilities are the mean of the members' own."""
    first = _saved_model(tmp_path / "m")
    torch.manual_seed(1)
    network = IntentLSTM(ModelConfig(input_size=5, layers=2, units=8)).eval()
    second = IntentModel(network=network, window=first.window, standardiser=Standardiser((1.0,) * 5, (2.0,) * 5))
    ensemble = IntentModel(network=first.network, window=first.window, standardiser=first.standardiser, members=[second])
    windows = np.random.default_rng(3).normal(size=(9, first.window.window_frames, 5)).astype(np.float32)
    alone = [first.predict_raw(windows), second.predict_raw(windows)]
    assert np.abs(alone[0] - alone[1]).max() > 1e-3  # two different members, so the mean says something
    calls = []
    original = WindowConfig.encode
    monkeypatch.setattr(WindowConfig, "encode", lambda self, features: calls.append(len(features)) or original(self, features))
    np.testing.assert_allclose(ensemble.predict_raw(windows), (alone[0] + alone[1]) / 2, atol=1e-6)
    assert calls == [9]


def test_checkpoint_round_trip(tmp_path: Path) -> None:
    model = _saved_model(tmp_path / "m")
    loaded = IntentModel.load(tmp_path / "m")
    windows = np.random.default_rng(0).normal(size=(6, 20, 5)).astype(np.float32)
    np.testing.assert_allclose(loaded.predict_raw(windows), model.predict_raw(windows), atol=1e-6)
    assert loaded.window == model.window and loaded.architecture == model.architecture
    config = json.loads((tmp_path / "m" / "config.json").read_text())
    assert config["features"] == ["xCenter", "yCenter", "heading", "xVelocity", "yVelocity"]
    assert config["classes"] == ["straight", "left", "right"]


def test_corrupt_missing_and_mismatched_checkpoints_give_one_clear_error(tmp_path: Path) -> None:
    folder = tmp_path / "m"
    _saved_model(folder)
    weights = folder / "weights.safetensors"
    original = weights.read_bytes()
    weights.write_bytes(b"\x00\x01garbage")
    with pytest.raises(ModelFileError, match="corrupt or not a safetensors file"):
        IntentModel.load(folder)
    weights.write_bytes(original)
    config_path = folder / "config.json"
    config = json.loads(config_path.read_text())
    config["architecture"]["units"] = 16
    config_path.write_text(json.dumps(config))
    with pytest.raises(ModelFileError, match=r"do not match config.json: .* has shape"):
        IntentModel.load(folder)
    config_path.write_text("{not json")
    with pytest.raises(ModelFileError, match="is not valid JSON"):
        IntentModel.load(folder)
    weights.unlink()
    with pytest.raises(ModelFileError, match="does not exist"):
        IntentModel.load(tmp_path / "absent")


def test_weights_load_without_executing_code(tmp_path: Path) -> None:
    """A pickle dressed as weights is refused, never unpickled."""
    folder = tmp_path / "m"
    _saved_model(folder)
    marker = tmp_path / "executed"

    class Exploit:
        def __reduce__(self):
            return (Path.touch, (marker,))

    import pickle

    (folder / "weights.safetensors").write_bytes(pickle.dumps(Exploit()))
    with pytest.raises(ModelFileError):
        IntentModel.load(folder)
    assert not marker.exists()


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (lambda c: c["architecture"].update(units=1_000_000), "units must be 4 to 1024, got 1000000"),
        (lambda c: c["architecture"].update(layers=100), "layers must be 1 to 8, got 100"),
        (lambda c: c.update(features=["xCenter", "yCenter", "heading", "xVelocity", "latVelocity"]), "lists features"),
        (lambda c: c["normalisation"].update(std=[1.0, 0.0, 1.0, 1.0, 1.0]), "positive, finite deviations"),
        (lambda c: c["normalisation"].update(mean=[float("nan")] * 5), "finite means"),
        (lambda c: c["normalisation"].update(quantiles=[[0.0, 1.0]] * 4), "must be 5 rows (one per feature)"),
        (lambda c: c["normalisation"].update(quantiles=[[1.0, 0.0]] * 5), "finite, ascending values"),
        # #32: bounded before anything is allocated (a million-frame window took 95 s and 6.4 GB).
        (lambda c: c["window"].update(window_frames=1_000_000), "window_frames must be between 1 and 250 (10 s), got 1000000"),
        (lambda c: c["window"].update(window_frames=10**12), "window_frames must be between 1 and 250"),
        (lambda c: c["window"].update(window_frames=1e400), "OverflowError"),
        (lambda c: c["window"].update(frame_rate_hz=1e5), "frame_rate_hz must be between 0.1 and 1000"),
        (lambda c: c["window"].update(horizon_s=1e308), "horizon_s must be 0 to 10, got"),
        (lambda c: c["architecture"].update(num_classes=10**9), "num_classes must be between 2 and 16"),
        (lambda c: c["architecture"].update(num_classes=4), "has 4 output classes (expected 3)"),
        (lambda c: c.update(ensemble_members="members/1"), "ensemble_members must be a list of at most 8 folders"),
        (lambda c: c.update(ensemble_members=["members/1"] * 9), "ensemble_members must be a list of at most 8 folders"),
        (lambda c: c.update(ensemble_members=["members/.."]), "ensemble member 'members/..' is not a folder inside"),
        (lambda c: c.update(ensemble_members=["members/../../elsewhere"]), "is not a folder inside"),
        (lambda c: c.update(ensemble_members=["members/absent"]), "ensemble member 'members/absent' is not a folder inside"),
        (lambda c: c.update(ensemble_members=[7]), "ensemble member 7 is not a folder inside"),
    ],
)
def test_an_out_of_bounds_or_inconsistent_config_is_refused(tmp_path: Path, edit, expected: str) -> None:
    folder = tmp_path / "m"
    _saved_model(folder)
    config_path = folder / "config.json"
    config = json.loads(config_path.read_text())
    edit(config)
    config_path.write_text(json.dumps(config))
    with pytest.raises(ModelFileError, match=re.escape(expected)):
        IntentModel.load(folder)


def test_ensemble_members_lie_inside_the_model_and_list_no_members(tmp_path: Path) -> None:
    """#32: ``members/../../elsewhere`` loaded another folder's network; ``members/..`` loaded the
    model itself about 370 times (815 MB) before an OSError."""
    folder = tmp_path / "m"
    _saved_model(folder)
    _saved_model(tmp_path / "elsewhere")
    (folder / "members").mkdir()
    _saved_model(folder / "members" / "1")
    config_path = folder / "config.json"
    config = json.loads(config_path.read_text())
    config_path.write_text(json.dumps({**config, "ensemble_members": ["members/1"]}))
    assert len(IntentModel.load(folder).members) == 1
    (folder / "members" / "2").symlink_to(tmp_path / "elsewhere")  # a link out of the folder
    config_path.write_text(json.dumps({**config, "ensemble_members": ["members/2"]}))
    with pytest.raises(ModelFileError, match="ensemble member 'members/2' is not a folder inside"):
        IntentModel.load(folder)
    member_config = folder / "members" / "1" / "config.json"
    member_config.write_text(json.dumps({**json.loads(member_config.read_text()), "ensemble_members": ["members/1"]}))
    config_path.write_text(json.dumps({**config, "ensemble_members": ["members/1"]}))
    with pytest.raises(ModelFileError, match="an ensemble member lists members of its own"):
        IntentModel.load(folder)


def test_an_oversized_config_is_refused_unread(tmp_path: Path) -> None:
    folder = tmp_path / "m"
    _saved_model(folder)
    config_path = folder / "config.json"
    config = json.loads(config_path.read_text())
    config_path.write_text(json.dumps({**config, "padding": "x" * (5 * 2**20)}))
    with pytest.raises(ModelFileError, match=r"is 5 MB: at most 4 MB is read"):
        IntentModel.load(folder)


def test_a_model_with_nan_weights_is_refused_not_scored(tmp_path: Path) -> None:
    from safetensors.torch import load_file, save_file

    folder = tmp_path / "m"
    _saved_model(folder)
    weights = folder / "weights.safetensors"
    state = load_file(str(weights))
    name = next(key for key in state if key.startswith("head.weight"))
    state[name][0, 0] = float("nan")
    save_file(state, str(weights))
    with pytest.raises(ModelFileError, match=f"broken: {name} holds NaN"):
        IntentModel.load(folder)


def _model_with_trees(folder: Path, trees_weight: float) -> tuple[IntentModel, np.ndarray, object]:
    """A 5-input model whose own trees (scikit-learn's, fitted on its windows) take ``trees_weight``; the
    windows, and the fitted scikit-learn trees to compare with."""
    from intent_core.model.fitted_baselines import FittedTrees
    from intent_core.model.metrics import TreesBaseline
    from intent_core.model.windows import WindowSet

    rng = np.random.default_rng(3)
    window = WindowConfig(feature_set="5")
    features = rng.normal(size=(300, window.window_frames, 5)).astype(np.float32)
    label = rng.integers(0, 3, size=300)
    features[:, :, 2] += label[:, None] * 1.5  # the third input tells the class, noisily
    windows = WindowSet(
        features=features, label=label, recording_id=np.ones(300, dtype=np.int64), track_id=np.arange(300), end_frame=np.arange(300),
        time_to_event_s=np.zeros(300), padded_frames=np.zeros(300, dtype=np.int64), columns=window.columns,
    )  # fmt: skip
    first = _saved_model(folder.parent / f"{folder.name}-network")
    training = TrainConfig(trees_weight=trees_weight)
    model = IntentModel(first.network, window, first.standardiser, training=training, trees=FittedTrees.fit(windows, seed=0))
    model.save(folder)
    return model, features, TreesBaseline.fit(features, label, window.columns, seed=0)


def test_a_model_with_trees_blends_their_probabilities_and_round_trips(tmp_path: Path) -> None:
    """#28: the trees take ``trees_weight`` of the probabilities, the networks the rest; the trees
    travel in the model's own trees.safetensors and predict as scikit-learn's after a reload."""
    model, features, fitted = _model_with_trees(tmp_path / "m", trees_weight=0.3)
    plain = IntentModel.load(tmp_path / "m-network")
    networks = plain.predict_raw(features)
    trees = fitted.predict_proba(features, model.window.columns)  # type: ignore[attr-defined]
    assert not np.allclose(trees, networks, atol=0.1), "the two parts differ, so the blend shows"
    loaded = IntentModel.load(tmp_path / "m")
    assert (tmp_path / "m" / "trees.safetensors").is_file() and loaded.trees_weight == pytest.approx(0.3)
    np.testing.assert_allclose(loaded.predict_raw(features), 0.7 * networks + 0.3 * trees, atol=1e-5)
    parts = loaded.predict_parts(features)
    np.testing.assert_allclose(parts[0], networks, atol=1e-6)
    assert parts[1] is not None
    np.testing.assert_allclose(parts[1], trees, atol=1e-9)
    # Without its trees a model predicts with its networks alone, and says so in its config.
    IntentModel(plain.network, plain.window, plain.standardiser, training=TrainConfig(trees_weight=0.3)).save(tmp_path / "none")
    assert json.loads((tmp_path / "none" / "config.json").read_text())["training"]["trees_weight"] == 0.0
    np.testing.assert_allclose(IntentModel.load(tmp_path / "none").predict_raw(features), networks, atol=1e-6)


def test_a_model_whose_trees_are_missing_or_damaged_is_one_sentence(tmp_path: Path) -> None:
    _model_with_trees(tmp_path / "m", trees_weight=0.5)
    trees = tmp_path / "m" / "trees.safetensors"
    trees.write_bytes(b"not a safetensors file")
    with pytest.raises(ModelFileError, match=r"^Trees file .*trees\.safetensors cannot be read \(.*\); expected a safetensors file"):
        IntentModel.load(tmp_path / "m")
    trees.unlink()
    with pytest.raises(ModelFileError, match=r"gives trees 0\.5 of its probabilities, but .*trees\.safetensors is missing"):
        IntentModel.load(tmp_path / "m")
