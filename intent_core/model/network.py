"""The intention LSTM (paper II-D and III): the network and its forward pass over windows
(:func:`predict_proba`, which training, evaluation and playback share); files are :mod:`checkpoint`'s.

Stacked LSTM layers with batch normalisation between them and a softmax head over straight, left,
right; with ``exit_mask`` (``--exit-mask``, junction inputs only) the head gives no probability to a
maneuver with no exit road that way, and the LSTM never reads which exits there are (see
:class:`ModelConfig`; measured for the transfer preset and not kept: README).
``activation`` follows Keras: it replaces tanh on the cell candidate and on the cell output, while
the input, forget and output gates stay sigmoid. For tanh that is exactly torch's fused
``nn.LSTM``, which is then used; relu and sigmoid use :class:`KerasLSTMLayer`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, Final

import numpy as np
import torch
from torch import nn

from intent_core.model.features import MANEUVER_CLASSES
from intent_core.model.junction import EXIT_PRESENCE_COLUMNS, SECTORS
from intent_core.model.settings import MAX_CLASSES, MAX_INPUT_SIZE, ArchitectureConfig

EXIT_MASK_LOGIT: Final[float] = 8.0
"""What a maneuver with no exit road that way loses from its logit (``exit_mask``): e^-8, about
0.03% of its probability. Not minus infinity: a label may name a maneuver for which the roadmap's
geometry places no exit (its transitions decide the label), and that loss must stay finite."""
EXIT_ABSENT_AT_MOST: Final[float] = 0.5
"""An exit-presence input (0 or 1, never standardised) at or below this at a window's last frame
means no exit road lies that maneuver's way: the networks' mask and the model's trees read it alike."""
PRESENCE_OF_CLASS: Final[dict[str, str]] = {maneuver: f"jExit{infix}" for maneuver, infix, _ in SECTORS}
"""The junction input that says whether an exit road lies each maneuver's way."""


@dataclass(frozen=True)
class ModelConfig:
    """The network's config: the architecture plus its input size (config.json's ``architecture``).

    With ``exit_mask``, ``mask_inputs`` are the inputs (one per class, in MANEUVER_CLASSES' order)
    that say whether an exit road lies that way: 0 or 1, passed to the network unstandardised
    (:meth:`intent_core.model.windows.Standardiser.fit`'s ``raw_columns``). The LSTM does not read
    them; they mask the head's logits at the window's last frame.

    With ``input_bins`` B, the inputs are the F standardised features, then B piecewise-linear bins
    of each in turn (:meth:`intent_core.model.windows.Standardiser.transform`): input_size is
    F * (1 + B), and ``mask_inputs`` index the first F (their bins stay out of the LSTM too)."""

    input_size: int
    layers: int = 3
    units: int = 128
    activation: str = "relu"
    bidirectional_first: bool = False
    dropout: float = 0.0
    input_dropout: float = 0.0
    l2: float = 0.0
    exit_mask: bool = False
    input_bins: int = 0
    num_classes: int = len(MANEUVER_CLASSES)
    mask_inputs: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if not 1 <= self.input_size <= MAX_INPUT_SIZE:
            raise ValueError(f"input_size must be 1 to {MAX_INPUT_SIZE}, got {self.input_size}")
        if not 2 <= self.num_classes <= MAX_CLASSES:
            raise ValueError(f"num_classes must be between 2 and {MAX_CLASSES}, got {self.num_classes}")
        ArchitectureConfig.from_dict(asdict(self))  # the architecture's bounds, stated once on its settings
        if not isinstance(self.mask_inputs, (list, tuple)) or not all(
            isinstance(i, int) and not isinstance(i, bool) for i in self.mask_inputs
        ):
            raise ValueError(f"mask_inputs must be a list of input indices, got {self.mask_inputs!r}")
        object.__setattr__(self, "mask_inputs", tuple(self.mask_inputs))
        if self.input_size % (1 + self.input_bins):
            raise ValueError(
                f"input_size must be the features times {1 + self.input_bins} (input_bins {self.input_bins}), got {self.input_size}"
            )
        wanted = self.num_classes if self.exit_mask else 0
        if (
            len(self.mask_inputs) != wanted
            or len(set(self.mask_inputs)) != len(self.mask_inputs)
            or not all(0 <= i < self.features for i in self.mask_inputs)
            or self.features - len(self.mask_inputs) < 1
        ):
            raise ValueError(
                f"mask_inputs must be {wanted} distinct indices of the {self.features} features (exit_mask {self.exit_mask}), "
                f"leaving the LSTM at least one, got {list(self.mask_inputs)}"
            )

    @classmethod
    def of(cls, architecture: ArchitectureConfig, input_names: tuple[str, ...]) -> ModelConfig:
        """The network for ``architecture`` over the inputs ``input_names`` (``exit_mask`` finds the
        exits' presence among them)."""
        mask_inputs: tuple[int, ...] = ()
        if architecture.exit_mask:
            wanted = [PRESENCE_OF_CLASS[maneuver] for maneuver in MANEUVER_CLASSES]
            missing = [name for name in wanted if name not in input_names]
            if missing:
                raise ValueError(
                    f"exit_mask needs the junction inputs {', '.join(EXIT_PRESENCE_COLUMNS)} (the feature sets entry and junction), "
                    f"and the inputs have no {', '.join(missing)}"
                )
            mask_inputs = tuple(input_names.index(name) for name in wanted)
        return cls(input_size=len(input_names) * (1 + architecture.input_bins), **architecture.to_dict(), mask_inputs=mask_inputs)

    @property
    def features(self) -> int:
        """The window's features F (the inputs without their bins)."""
        return self.input_size // (1 + self.input_bins)

    def kept_inputs(self) -> list[int]:
        """The inputs the LSTM reads: all but ``mask_inputs`` and their bins."""
        masked = set(self.mask_inputs)
        bins = self.input_bins
        kept = [index for index in range(self.features) if index not in masked]
        return kept + [self.features + index * bins + step for index in kept for step in range(bins)]

    @property
    def architecture(self) -> ArchitectureConfig:
        """The architecture part (without the input size)."""
        return ArchitectureConfig.from_dict(asdict(self))

    def to_dict(self) -> dict[str, Any]:
        """config.json's ``architecture`` (input size included)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ModelConfig:
        """Inverse of :meth:`to_dict`; unknown keys are ignored."""
        return cls(**{key: data[key] for key in cls.__dataclass_fields__ if key in data})


_ACTIVATION_FUNCTIONS = {"relu": torch.relu, "tanh": torch.tanh, "sigmoid": torch.sigmoid}


def _activation_grad(activation: str, post: torch.Tensor) -> torch.Tensor:
    """d act(x) / dx from the output ``post`` of the activation (relu: 1 where the output is
    positive, as torch's own relu backward counts it)."""
    if activation == "relu":
        return (post > 0).to(post.dtype)
    if activation == "tanh":
        return 1.0 - post * post
    return post * (1.0 - post)


def _relu_out(values: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
    return torch.clamp_min(values, 0.0, out=out)


# The activations written into a given buffer (torch.relu has no ``out``; clamp_min is the same).
_ACTIVATIONS_OUT: dict[str, Callable[..., torch.Tensor]] = {"relu": _relu_out, "tanh": torch.tanh, "sigmoid": torch.sigmoid}


class _KerasLSTMFunction(torch.autograd.Function):
    """The whole layer's forward and backward through time, by hand, time-major inside.

    Autograd over the time loop records about ten nodes per step and replays them one by one;
    here each step is seven tensor operations forward and six backward, and every product that
    does not depend on the recurrence (the input projection, the gate derivatives, the input and
    weight gradients) is done once for all steps. Same maths as
    :meth:`KerasLSTMLayer.reference_forward` (a test checks values and gradients).
    """

    @staticmethod
    def forward(
        ctx: Any, inputs: torch.Tensor, weight_ih: torch.Tensor, weight_hh: torch.Tensor, bias: torch.Tensor, activation: str
    ) -> torch.Tensor:
        steps, batch, _ = inputs.shape
        size = weight_hh.shape[1]
        time_major = inputs.reshape(steps * batch, -1)
        projected = torch.addmm(bias, time_major, weight_ih.t()).view(steps, batch, 4 * size)
        recurrent = weight_hh.t()
        act_out = _ACTIVATIONS_OUT[activation]
        # Per step: the gate activations (sigmoid of i, f, o; act of g in the g slot), the cells
        # (cells[0] the zero initial one), act(cell) and the hidden states (hiddens[0] zero).
        gates = inputs.new_empty(steps, batch, 4 * size)
        cells = inputs.new_empty(steps + 1, batch, size)
        cell_acts = inputs.new_empty(steps, batch, size)
        hiddens = inputs.new_empty(steps + 1, batch, size)
        cells[0].zero_()
        hiddens[0].zero_()
        candidate = slice(2 * size, 3 * size)
        for step in range(steps):
            pre = torch.addmm(projected[step], hiddens[step], recurrent)
            gate = gates[step]
            torch.sigmoid(pre, out=gate)
            act_out(pre[:, candidate], out=gate[:, candidate])
            torch.addcmul(gate[:, size : candidate.start] * cells[step], gate[:, :size], gate[:, candidate], out=cells[step + 1])
            act_out(cells[step + 1], out=cell_acts[step])
            torch.mul(gate[:, 3 * size :], cell_acts[step], out=hiddens[step + 1])
        ctx.activation = activation
        ctx.save_for_backward(time_major, weight_ih, weight_hh, gates, cells, cell_acts, hiddens)
        return hiddens[1:]

    @staticmethod
    def backward(ctx: Any, grad_output: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        time_major, weight_ih, weight_hh, gates, cells, cell_acts, hiddens = ctx.saved_tensors
        activation = ctx.activation
        steps, batch, four_size = gates.shape
        size = four_size // 4
        i_gate, f_gate, g_gate, o_gate = gates.split(size, dim=2)
        # Everything the recurrence does not change, for all steps at once:
        #   dG_i = dc * g * s_i',  dG_f = dc * c_prev * s_f',  dG_g = dc * s_i * act'(g)  (one factor per slot)
        #   dG_o = dh * act(c) * s_o',  and dc gains dh * o * act'(c).
        by_cell = torch.cat(
            [g_gate * i_gate * (1.0 - i_gate), cells[:-1] * f_gate * (1.0 - f_gate), i_gate * _activation_grad(activation, g_gate)], dim=2
        ).view(steps, batch, 3, size)
        by_hidden = cell_acts * o_gate * (1.0 - o_gate)
        cell_from_hidden = o_gate * _activation_grad(activation, cell_acts)
        grad_gates = gates.new_empty(steps, batch, four_size)
        grad_hidden = gates.new_zeros(batch, size)
        grad_cell = gates.new_zeros(batch, size)
        for step in range(steps - 1, -1, -1):
            grad_h = grad_output[step] + grad_hidden
            grad_cell = torch.addcmul(grad_cell, grad_h, cell_from_hidden[step])
            grad = grad_gates[step]
            torch.mul(by_cell[step], grad_cell.unsqueeze(1), out=grad[:, : 3 * size].view(batch, 3, size))
            torch.mul(grad_h, by_hidden[step], out=grad[:, 3 * size :])
            grad_cell = grad_cell * f_gate[step]
            grad_hidden = grad @ weight_hh
        flat_grad = grad_gates.view(steps * batch, four_size)
        grad_inputs = (flat_grad @ weight_ih).view(steps, batch, -1)
        grad_weight_ih = flat_grad.t() @ time_major
        grad_weight_hh = flat_grad.t() @ hiddens[:-1].reshape(steps * batch, size)
        return grad_inputs, grad_weight_ih, grad_weight_hh, flat_grad.sum(dim=0), None


class KerasLSTMLayer(nn.Module):
    """One LSTM layer with a configurable activation (Keras semantics), batch first.

    Parameters use nn.LSTM's layout (gates i, f, g, o stacked), so weights copy across.
    ``forward`` runs the hand-written time loop of :class:`_KerasLSTMFunction`;
    ``reference_forward`` is the plain autograd version it is tested against.
    """

    def __init__(self, input_size: int, hidden_size: int, activation: str) -> None:
        super().__init__()
        self.hidden_size = hidden_size
        self.activation = activation
        self.weight_ih = nn.Parameter(torch.empty(4 * hidden_size, input_size))
        self.weight_hh = nn.Parameter(torch.empty(4 * hidden_size, hidden_size))
        self.bias = nn.Parameter(torch.zeros(4 * hidden_size))

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """(T, N, I) -> (T, N, H), time-major like every layer here."""
        if not torch.is_grad_enabled():
            # Inference keeps nothing for a backward pass: the plain loop is the lighter one.
            return self.reference_forward(inputs)
        output: torch.Tensor = _KerasLSTMFunction.apply(  # type: ignore[no-untyped-call]
            inputs.contiguous(), self.weight_ih, self.weight_hh, self.bias, self.activation
        )
        return output

    def reference_forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """(T, N, I) -> (T, N, H), step by step through autograd: the definition of the layer."""
        act = _ACTIVATION_FUNCTIONS[self.activation]
        steps, batch, _ = inputs.shape
        size = self.hidden_size
        projected = torch.nn.functional.linear(inputs, self.weight_ih, self.bias)  # (T, N, 4H), all steps at once
        recurrent = self.weight_hh.t()
        hidden = inputs.new_zeros(batch, size)
        cell = inputs.new_zeros(batch, size)
        outputs = []
        for step in range(steps):
            gates = torch.addmm(projected[step], hidden, recurrent)
            # One sigmoid over all gates is cheaper than three calls; the candidate slice is unused.
            sigmoid = torch.sigmoid(gates)
            cell = sigmoid[:, size : 2 * size] * cell + sigmoid[:, :size] * act(gates[:, 2 * size : 3 * size])
            hidden = sigmoid[:, 3 * size :] * act(cell)
            outputs.append(hidden)
        return torch.stack(outputs)


class FusedLSTMLayer(nn.Module):
    """nn.LSTM (tanh) behind the same interface, with one combined bias like KerasLSTMLayer."""

    def __init__(self, input_size: int, hidden_size: int) -> None:
        super().__init__()
        self.lstm = nn.LSTM(input_size, hidden_size)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """(T, N, I) -> (T, N, H), time-major."""
        output: torch.Tensor = self.lstm(inputs)[0]
        return output


def _make_layer(input_size: int, hidden_size: int, activation: str) -> nn.Module:
    return FusedLSTMLayer(input_size, hidden_size) if activation == "tanh" else KerasLSTMLayer(input_size, hidden_size, activation)


class BidirectionalLayer(nn.Module):
    """Two layers, one over reversed time, outputs concatenated (the paper's bidirectional variant)."""

    def __init__(self, input_size: int, hidden_size: int, activation: str) -> None:
        super().__init__()
        self.forward_layer = _make_layer(input_size, hidden_size, activation)
        self.backward_layer = _make_layer(input_size, hidden_size, activation)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """(T, N, I) -> (T, N, 2H), time-major."""
        ahead = self.forward_layer(inputs)
        behind = self.backward_layer(torch.flip(inputs, dims=[0])).flip(dims=[0])
        return torch.cat([ahead, behind], dim=2)


def _keras_init(model: nn.Module) -> None:
    """Keras defaults: Glorot-uniform kernels, orthogonal recurrent kernels, zero biases except a
    forget-gate bias of 1, Glorot-uniform head."""
    for module in model.modules():
        kernels: list[tuple[torch.Tensor, torch.Tensor]]
        biases: list[torch.Tensor]
        if isinstance(module, KerasLSTMLayer):
            kernels, biases = [(module.weight_ih, module.weight_hh)], [module.bias]
        elif isinstance(module, nn.LSTM):
            kernels = [(module.weight_ih_l0, module.weight_hh_l0)]  # type: ignore[list-item]
            biases = [module.bias_ih_l0, module.bias_hh_l0]  # type: ignore[list-item]
        elif isinstance(module, nn.Linear):
            nn.init.xavier_uniform_(module.weight)
            nn.init.zeros_(module.bias)
            continue
        else:
            continue
        for weight_ih, weight_hh in kernels:
            nn.init.xavier_uniform_(weight_ih)
            nn.init.orthogonal_(weight_hh)
        for bias in biases:
            nn.init.zeros_(bias)
        hidden = biases[0].numel() // 4
        with torch.no_grad():
            biases[0][hidden : 2 * hidden] = 1.0


class IntentLSTM(nn.Module):
    """LSTM stack -> last step -> linear head (logits over MANEUVER_CLASSES)."""

    kept_inputs: torch.Tensor
    """The inputs the LSTM reads (all but ``mask_inputs``)."""
    mask_inputs: torch.Tensor

    def __init__(self, config: ModelConfig, *, initialise: bool = True) -> None:
        """``initialise`` False skips the Keras initialisation (orthogonal recurrent kernels cost
        half a second for an ensemble): for a network whose every weight is loaded next."""
        super().__init__()
        self.config = config
        self.layers = nn.ModuleList()
        self.norms = nn.ModuleList()
        kept = config.kept_inputs()
        # Buffers, not weights: they follow the network to its device and stay out of its file.
        self.register_buffer("kept_inputs", torch.tensor(kept, dtype=torch.long), persistent=False)
        self.register_buffer("mask_inputs", torch.tensor(config.mask_inputs, dtype=torch.long), persistent=False)
        size = len(kept)
        for index in range(config.layers):
            if index == 0 and config.bidirectional_first:
                self.layers.append(BidirectionalLayer(size, config.units, config.activation))
                size = 2 * config.units
            else:
                self.layers.append(_make_layer(size, config.units, config.activation))
                size = config.units
            if index < config.layers - 1:
                self.norms.append(nn.BatchNorm1d(size))
        self.dropout = nn.Dropout(config.dropout)
        self.head = nn.Linear(size, config.num_classes)
        if initialise:
            _keras_init(self)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """(N, T, F) standardised windows -> (N, classes) logits. The layers run time-major.
        With ``exit_mask`` a class whose exit is absent at the last frame loses EXIT_MASK_LOGIT."""
        absent = None
        if self.config.mask_inputs:
            absent = inputs[:, -1].index_select(1, self.mask_inputs) <= EXIT_ABSENT_AT_MOST
            inputs = inputs.index_select(2, self.kept_inputs)
        if self.training and self.config.input_dropout > 0:
            inputs = self._hide_inputs(inputs)
        hidden = inputs.transpose(0, 1).contiguous()
        for index, layer in enumerate(self.layers):
            hidden = layer(hidden)
            if index < len(self.norms):
                # Time-major, (T*N, H) rows: the statistics per unit over batch and time, as
                # BatchNorm1d over (N, H, T) takes them, without a transposed copy.
                steps, batch, size = hidden.shape
                hidden = self.norms[index](hidden.reshape(steps * batch, size)).view(steps, batch, size)
            hidden = self.dropout(hidden)
        logits: torch.Tensor = self.head(hidden[-1])
        if absent is not None:
            logits = logits - EXIT_MASK_LOGIT * absent.to(logits.dtype)
        return logits

    def _hide_inputs(self, inputs: torch.Tensor) -> torch.Tensor:
        """(N, T, I) LSTM inputs with each window's inputs hidden at ``input_dropout``: an input is
        hidden for the whole window, its bins with it, by setting it to 0 (after the standardiser,
        about its training median), not scaled up as dropout is. At a junction it never saw one input
        can read unlike at any training junction (its drivers brake elsewhere, keep to another part
        of the lane); a network that learnt to do without each one in turn leans on none alone (#28)."""
        batch = inputs.shape[0]
        features = len(self.kept_inputs) // (1 + self.config.input_bins)
        kept = (torch.rand(batch, 1, features, device=inputs.device) >= self.config.input_dropout).to(inputs.dtype)
        # The LSTM's inputs are its features, then each feature's bins in the same order (kept_inputs).
        return inputs * torch.cat([kept, kept.repeat_interleave(self.config.input_bins, dim=2)], dim=2)

    def l2_penalty(self) -> torch.Tensor:
        """Keras-style L2 on the kernels: l2 * sum of squared weights (biases and norms excluded)."""
        total = torch.zeros(())
        for name, parameter in self.named_parameters():
            if "weight" in name and "norms" not in name:
                total = total + parameter.pow(2).sum()
        return self.config.l2 * total


PREDICT_BATCH: Final[int] = 1024
"""Windows a network runs on at once (bounds the memory of a long prediction)."""


@torch.no_grad()
def predict_proba(model: IntentLSTM, standardised: np.ndarray, device: torch.device | None = None) -> np.ndarray:
    """Class probabilities (N, classes) of standardised windows (N, W, F), in eval mode."""
    device = device or next(model.parameters()).device
    model.eval()
    outputs = []
    for start in range(0, len(standardised), PREDICT_BATCH):
        batch = torch.from_numpy(standardised[start : start + PREDICT_BATCH]).to(device)
        outputs.append(torch.softmax(model(batch), dim=1).cpu().numpy())
    if not outputs:
        return np.zeros((0, model.config.num_classes), dtype=np.float32)
    return np.concatenate(outputs)
