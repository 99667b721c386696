"""The LSTM: Keras semantics, training on a toy problem, determinism, checkpoints."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from intent_core.model.checkpoint import IntentModel, ModelFileError
from intent_core.model.network import IntentLSTM, KerasLSTMLayer, ModelConfig
from intent_core.model.settings import TrainConfig, WindowConfig
from intent_core.model.training import train_model
from intent_core.model.windows import Standardiser, WindowSet


def test_keras_cell_with_tanh_matches_torch_lstm() -> None:
    torch.manual_seed(0)
    reference = torch.nn.LSTM(5, 8)
    cell = KerasLSTMLayer(5, 8, "tanh")
    with torch.no_grad():
        cell.weight_ih.copy_(reference.weight_ih_l0)
        cell.weight_hh.copy_(reference.weight_hh_l0)
        cell.bias.copy_(reference.bias_ih_l0 + reference.bias_hh_l0)
    inputs = torch.randn(12, 4, 5)  # time-major (T, N, F)
    torch.testing.assert_close(cell(inputs), reference(inputs)[0], atol=1e-6, rtol=1e-5)
    torch.testing.assert_close(cell.reference_forward(inputs), reference(inputs)[0], atol=1e-6, rtol=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("activation", ["relu", "tanh", "sigmoid"])
def test_hand_written_backward_equals_autograd_of_the_reference_cell(activation: str) -> None:
    """The fast layer (its own backward through time) against autograd over the plain loop:
    same outputs and same gradients for the inputs and every parameter, in float64."""
    torch.manual_seed(2)
    cell = KerasLSTMLayer(6, 5, activation).double()
    for parameter in cell.parameters():
        torch.nn.init.uniform_(parameter, -0.8, 0.8)
    inputs = torch.randn(9, 4, 6, dtype=torch.float64, requires_grad=True)
    fast, reference = cell(inputs), cell.reference_forward(inputs)
    torch.testing.assert_close(fast, reference, atol=1e-12, rtol=1e-10)
    upstream = torch.randn_like(fast)
    wanted = [inputs, *cell.parameters()]
    for got, expected in zip(torch.autograd.grad(fast, wanted, upstream), torch.autograd.grad(reference, wanted, upstream), strict=True):
        torch.testing.assert_close(got, expected, atol=1e-12, rtol=1e-10)
    assert torch.autograd.gradcheck(lambda x: cell(x), (inputs,))


def test_relu_activation_replaces_tanh_only_on_candidate_and_output() -> None:
    """One step by hand: gates sigmoid, candidate and cell output relu."""
    torch.manual_seed(1)
    cell = KerasLSTMLayer(3, 2, "relu")
    for parameter in cell.parameters():
        torch.nn.init.uniform_(parameter, -1, 1)
    x = torch.randn(1, 1, 3)
    gates = x[0, 0] @ cell.weight_ih.T + cell.bias
    i, _forget, g, o = gates.chunk(4)  # the forget gate multiplies the zero initial cell
    expected_cell = torch.sigmoid(i) * torch.relu(g)
    expected = torch.sigmoid(o) * torch.relu(expected_cell)
    torch.testing.assert_close(cell(x)[0, 0], expected)


@pytest.mark.parametrize("activation", ["relu", "tanh", "sigmoid"])
def test_model_shapes_with_all_options(activation: str) -> None:
    config = ModelConfig(input_size=7, layers=3, units=16, activation=activation, bidirectional_first=True, dropout=0.1, l2=1e-3)
    model = IntentLSTM(config)
    logits = model(torch.randn(5, 20, 7))
    assert logits.shape == (5, 3)
    assert len(model.norms) == 2, "batch norm between the layers"
    assert float(model.l2_penalty().detach()) > 0
    if activation == "tanh":
        assert any(isinstance(m, torch.nn.LSTM) for m in model.modules()), "tanh uses torch's fused LSTM"


def test_model_config_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="activation must be one of relu, tanh, sigmoid, got 'gelu'"):
        ModelConfig(input_size=5, activation="gelu")
    with pytest.raises(ValueError, match="dropout"):
        ModelConfig(input_size=5, dropout=1.5)


def _toy(count: int, seed: int) -> WindowSet:
    """Separable: the class is the sign of the drift of feature 0 over the window (none, up, down)."""
    rng = np.random.default_rng(seed)
    label = rng.integers(0, 3, count)
    slope = np.array([0.0, 1.0, -1.0])[label]
    time = np.linspace(0, 1, 20)
    features = rng.normal(0, 0.1, (count, 20, 2)).astype(np.float32)
    features[:, :, 0] += (slope[:, None] * time[None, :] * 3).astype(np.float32)
    zeros = np.zeros(count, dtype=np.int64)
    return WindowSet(features, label.astype(np.int64), zeros, np.arange(count), zeros, np.full(count, 3.0), zeros, ("a", "b"))


def test_tiny_training_run_learns_a_separable_problem() -> None:
    train, val = _toy(600, 0), _toy(200, 1)
    config = ModelConfig(input_size=2, layers=2, units=16)
    trained = train_model(train, val, config, TrainConfig(epochs=8, seed=0))
    assert trained.history[-1].val_accuracy > 0.95
    assert trained.history[-1].train_loss < trained.history[0].train_loss


def test_training_is_deterministic_on_cpu_and_can_be_cancelled() -> None:
    train, val = _toy(200, 0), _toy(50, 1)
    config = ModelConfig(input_size=2, layers=1, units=8)
    first = train_model(train, val, config, TrainConfig(epochs=2, seed=5, device="cpu"))
    second = train_model(train, val, config, TrainConfig(epochs=2, seed=5, device="cpu"))
    assert [r.train_loss for r in first.history] == [r.train_loss for r in second.history]
    cancelled = train_model(train, val, config, TrainConfig(epochs=5, seed=5), on_epoch=lambda record, total: record.epoch < 2)
    assert cancelled.cancelled and len(cancelled.history) == 2


def test_early_stopping_restores_the_best_epoch() -> None:
    train, val = _toy(200, 0), _toy(50, 1)
    config = ModelConfig(input_size=2, layers=1, units=8)
    trained = train_model(train, val, config, TrainConfig(epochs=40, seed=0, learning_rate=0.05, patience=2, monitor="val_loss"))
    assert trained.stopped_early and len(trained.history) < 40
    losses = [record.val_loss for record in trained.history]
    best = min(losses)
    assert losses[-1] > best + 1e-4, "the last epoch is worse than the best (else nothing is restored)"
    # The returned weights are the best epoch's: their validation loss, computed here by hand.
    from intent_core.model.network import predict_proba

    probabilities = predict_proba(trained.model, trained.standardiser.transform(val.features))
    loss = float(-np.mean(np.log(probabilities[np.arange(len(val)), val.label])))
    assert loss == pytest.approx(best, abs=1e-4)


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
        (lambda c: c["architecture"].update(units=1_000_000), "may be at most 8, 1024 and 64, got 2, 1000000, 5"),
        (lambda c: c["architecture"].update(layers=100), "may be at most 8, 1024 and 64, got 100"),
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
        (lambda c: c["window"].update(horizon_s=1e308), "horizon_s must be between 0 and 10 s"),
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


def test_validation_scores_are_the_metrics_of_the_models_own_predictions_even_when_all_wrong() -> None:
    """The validation loss, accuracy and macro-F1 of an epoch, against sklearn on the network's
    predictions; a set the network gets wholly wrong scores a macro-F1 of 0, not a missing one."""
    from sklearn.metrics import f1_score

    from intent_core.model.network import predict_proba
    from intent_core.model.training import _evaluate

    torch.manual_seed(3)
    network = IntentLSTM(ModelConfig(input_size=2, layers=1, units=8))
    network.eval()
    val = _toy(60, 4)
    predicted = predict_proba(network, val.features).argmax(axis=1)
    _, accuracy, macro_f1 = _evaluate(network, val.features, val.label, torch.device("cpu"))
    assert accuracy == pytest.approx(float(np.mean(predicted == val.label)))
    assert macro_f1 == pytest.approx(f1_score(val.label, predicted, labels=np.unique(val.label), average="macro", zero_division=0))
    never_predicted = next(k for k in range(3) if not np.any(predicted == k))
    all_wrong = np.full(len(val), never_predicted, dtype=np.int64)
    _, accuracy, macro_f1 = _evaluate(network, val.features, all_wrong, torch.device("cpu"))
    assert (accuracy, macro_f1) == (0.0, 0.0)


def test_an_epochs_training_loss_and_accuracy_are_over_every_batch() -> None:
    """One layer (no batch norm) and a learning rate too small to move the weights: every batch
    sees the initial network, so the epoch's figures are its loss and accuracy on all windows."""
    from intent_core.model.network import predict_proba

    train = _toy(300, 7)  # 10 batches of 32 (the last one 12)
    trained = train_model(train, train.subset(np.arange(0)), ModelConfig(input_size=2, layers=1, units=8), TrainConfig(
        epochs=1, seed=4, learning_rate=1e-30, balance=False, val_fraction=0.0,
    ))  # fmt: skip
    probabilities = predict_proba(trained.model, trained.standardiser.transform(train.features))
    record = trained.history[0]
    assert record.train_accuracy == pytest.approx(float(np.mean(probabilities.argmax(axis=1) == train.label)), abs=1e-12)
    assert record.train_loss == pytest.approx(float(-np.mean(np.log(probabilities[np.arange(len(train)), train.label]))), rel=1e-4)
