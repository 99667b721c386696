"""The network: the Keras-style LSTM cell against torch, its hand-written backward pass, shapes and bounds."""

from __future__ import annotations

import pytest
import torch

from intent_core.model.network import IntentLSTM, KerasLSTMLayer, ModelConfig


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


NAMES_WITH_EXITS = ("speed", "jExitLeft", "turn", "jExitStraight", "jExitRight")


def test_the_exit_mask_takes_a_fixed_logit_from_each_absent_maneuver_and_the_lstm_never_reads_the_exits() -> None:
    """#28: with ``exit_mask`` the exits' presence is no LSTM input (the network learnt which junction
    it was at from it); a maneuver without an exit that way loses EXIT_MASK_LOGIT at the last frame."""
    from intent_core.model.features import MANEUVER_CLASSES
    from intent_core.model.network import EXIT_MASK_LOGIT
    from intent_core.model.settings import ArchitectureConfig

    config = ModelConfig.of(ArchitectureConfig(layers=1, units=8, activation="tanh", exit_mask=True), NAMES_WITH_EXITS)
    assert MANEUVER_CLASSES == ("straight", "left", "right") and config.mask_inputs == (3, 1, 4)
    torch.manual_seed(0)
    network = IntentLSTM(config).eval()
    assert sum(p.numel() for p in network.parameters()) == sum(
        p.numel() for p in IntentLSTM(ModelConfig(input_size=2, layers=1, units=8, activation="tanh")).parameters()
    ), "the LSTM reads the two other inputs only"
    inputs = torch.randn(64, 10, 5)
    presence = torch.randint(0, 2, (64, 10, 3)).float()
    inputs[:, :, [3, 1, 4]] = presence
    everywhere = inputs.clone()
    everywhere[:, -1, [3, 1, 4]] = 1.0
    with torch.no_grad():
        masked, unmasked = network(inputs), network(everywhere)
        # Other exits at earlier frames change nothing: the LSTM never sees them.
        shuffled = inputs.clone()
        shuffled[:, :-1, [3, 1, 4]] = 1.0 - shuffled[:, :-1, [3, 1, 4]]
        torch.testing.assert_close(network(shuffled), masked)
    torch.testing.assert_close(unmasked - masked, EXIT_MASK_LOGIT * (1.0 - presence[:, -1]), atol=1e-5, rtol=0)
    probabilities = torch.softmax(masked, dim=1)
    absent = (presence[:, -1] == 0) & (presence[:, -1] == 1).any(dim=1, keepdim=True)  # (with no exit at all, nothing to prefer)
    assert absent.any() and float(probabilities[absent].max()) < 0.01


def test_the_exit_mask_needs_the_exits_among_the_inputs() -> None:
    from intent_core.model.settings import ArchitectureConfig

    with pytest.raises(ValueError, match=r"exit_mask needs the junction inputs.*no jExitStraight, jExitRight"):
        ModelConfig.of(ArchitectureConfig(exit_mask=True), ("speed", "jExitLeft", "turn"))
    with pytest.raises(ValueError, match="mask_inputs must be 3 distinct indices"):
        ModelConfig(input_size=5, exit_mask=True, mask_inputs=(1, 1, 2))
    with pytest.raises(ValueError, match="mask_inputs must be 0 distinct indices"):
        ModelConfig(input_size=5, mask_inputs=(0, 1, 2))
    with pytest.raises(ValueError, match="mask_inputs must be a list"):
        ModelConfig(input_size=5, exit_mask=True, mask_inputs=("a", 1, 2))  # type: ignore[arg-type]
    assert ModelConfig.from_dict({"input_size": 5, "exit_mask": True, "mask_inputs": [3, 1, 4]}).mask_inputs == (3, 1, 4)


def test_binned_inputs_widen_the_network_and_the_exit_mask_keeps_their_bins_out_of_the_lstm() -> None:
    """#28: with ``input_bins`` B the inputs are the F features and then B bins of each in turn; the
    exits the mask reads stay out of the LSTM with their bins."""
    from intent_core.model.settings import ArchitectureConfig, ModelSettings, TrainConfig

    config = ModelConfig.of(ArchitectureConfig(layers=1, units=8, activation="tanh", input_bins=2), NAMES_WITH_EXITS)
    assert (config.input_size, config.features, len(config.kept_inputs())) == (15, 5, 15)
    masked = ModelConfig.of(ArchitectureConfig(layers=1, units=8, activation="tanh", exit_mask=True, input_bins=2), NAMES_WITH_EXITS)
    # speed (0) and turn (2) and their bins: speed's at 5, 6 and turn's at 9, 10.
    assert masked.mask_inputs == (3, 1, 4) and masked.kept_inputs() == [0, 2, 5, 6, 9, 10]
    torch.manual_seed(0)
    network = IntentLSTM(masked).eval()
    inputs = torch.randn(16, 6, 15)
    changed = inputs.clone()
    changed[:, :-1, [1, 3, 4, 7, 8, 11, 12, 13, 14]] += 5.0  # the exits and their bins, before the last frame
    with torch.no_grad():
        torch.testing.assert_close(network(changed), network(inputs))
        changed[:, :, 5] += 5.0  # a bin of speed is read
        assert not torch.allclose(network(changed), network(inputs))
    with pytest.raises(ValueError, match="input_size must be the features times 3"):
        ModelConfig(input_size=7, input_bins=2)
    with pytest.raises(ValueError, match="input_bins needs the quantile normalisation"):
        ModelSettings(architecture=ArchitectureConfig(input_bins=4), training=TrainConfig(normalisation="standard"))


def test_input_dropout_hides_whole_inputs_with_their_bins_in_training_only() -> None:
    """#28: in training each window hides about ``input_dropout`` of its LSTM inputs, each for the
    whole window and with its bins (set to 0, not scaled); the exits the mask reads are never hidden;
    in eval mode nothing is, and without it training draws no random numbers for it."""
    from intent_core.model.settings import ArchitectureConfig

    config = ModelConfig.of(
        ArchitectureConfig(layers=1, units=8, activation="tanh", exit_mask=True, input_bins=2, input_dropout=0.3), NAMES_WITH_EXITS
    )
    torch.manual_seed(0)
    network = IntentLSTM(config)
    seen: list[torch.Tensor] = []
    network.layers[0].register_forward_hook(lambda module, args, output: seen.append(args[0].transpose(0, 1)))
    inputs = torch.rand(4000, 6, 15) + 1.0  # never 0 of itself
    network.train()
    network(inputs)
    read = seen[-1]  # (N, T, 6): speed, turn, then speed's two bins and turn's two bins
    assert read.shape == (4000, 6, 6)
    hidden = read[:, 0, :] == 0
    assert bool(((read == 0) == hidden[:, None, :]).all()), "an input is hidden for the whole window or not at all"
    assert torch.equal(hidden[:, 2], hidden[:, 0]) and torch.equal(hidden[:, 3], hidden[:, 0]), "speed's bins go with it"
    assert torch.equal(hidden[:, 4], hidden[:, 1]) and torch.equal(hidden[:, 5], hidden[:, 1]), "turn's bins go with it"
    assert abs(float(hidden[:, :2].float().mean()) - 0.3) < 0.02
    kept = ~hidden[:, 0]
    torch.testing.assert_close(read[kept][:, :, 0], inputs[kept][:, :, 0], msg="a kept input is not scaled")

    network.eval()
    plain = IntentLSTM(ModelConfig.from_dict({**config.to_dict(), "input_dropout": 0.0})).eval()
    plain.load_state_dict(network.state_dict())
    with torch.no_grad():
        torch.testing.assert_close(network(inputs[:64]), plain(inputs[:64]))
    plain.train()
    state = torch.random.get_rng_state()
    plain(inputs[:64])
    assert torch.equal(torch.random.get_rng_state(), state), "without input dropout the forward pass draws nothing"
