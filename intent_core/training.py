"""Training and prediction for the intention LSTM.

Adam, cross-entropy (softmax inside), batch 32 and 50 epochs by default, optional early stopping
on the validation loss (best weights restored). Seeded and deterministic on the CPU; CUDA is used
when present unless a device is given.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, Final

import numpy as np
import torch
from torch import nn

from intent_core.model import IntentLSTM, ModelConfig
from intent_core.windows import SPLIT_BY_TRACK, SPLITS, Standardiser, WindowSet

PREDICT_BATCH: Final[int] = 1024


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings; serialised into the model's config.json."""

    epochs: int = 50
    batch_size: int = 32
    learning_rate: float = 1e-3
    seed: int = 0
    val_fraction: float = 0.2
    split: str = SPLIT_BY_TRACK
    balance: bool = True
    patience: int | None = None
    device: str = "auto"

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1:
            raise ValueError(f"epochs and batch_size must be positive, got {self.epochs} and {self.batch_size}")
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate must be positive, got {self.learning_rate}")
        if self.split not in SPLITS:
            raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {self.split!r}")
        if self.patience is not None and self.patience < 1:
            raise ValueError(f"patience must be at least 1, got {self.patience}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        return cls(**{key: data[key] for key in cls.__dataclass_fields__ if key in data})


@dataclass
class EpochRecord:
    epoch: int
    train_loss: float
    train_accuracy: float
    val_loss: float | None
    val_accuracy: float | None
    seconds: float


EpochCallback = Callable[[EpochRecord, int], bool | None]
"""Called after each epoch with the record and the total epochs; returning False stops training."""
BatchCallback = Callable[[int, int, int], None]
"""Called after each batch with (epoch, batch, batches per epoch)."""


def resolve_device(name: str = "auto") -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def seed_everything(seed: int) -> None:
    torch.manual_seed(seed)
    np.random.seed(seed % (2**32))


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


def _evaluate(model: IntentLSTM, inputs: np.ndarray, labels: np.ndarray, device: torch.device) -> tuple[float, float]:
    probabilities = predict_proba(model, inputs, device)
    picked = probabilities[np.arange(len(labels)), labels]
    loss = float(-np.mean(np.log(np.clip(picked, 1e-12, 1.0))))
    return loss, float(np.mean(probabilities.argmax(axis=1) == labels))


@dataclass
class TrainedModel:
    model: IntentLSTM
    standardiser: Standardiser
    history: list[EpochRecord]
    stopped_early: bool
    cancelled: bool


def train_model(
    train: WindowSet,
    val: WindowSet,
    model_config: ModelConfig,
    train_config: TrainConfig,
    on_epoch: EpochCallback | None = None,
    on_batch: BatchCallback | None = None,
) -> TrainedModel:
    """Fit the standardiser on ``train`` (already balanced), then train; ``val`` may be empty."""
    if len(train) == 0:
        raise ValueError("No training windows: the training recordings have no labelled straight/left/right tracks.")
    seed_everything(train_config.seed)
    device = resolve_device(train_config.device)
    standardiser = Standardiser.fit(train.features)
    train_inputs = standardiser.transform(train.features)
    val_inputs = standardiser.transform(val.features)
    model = IntentLSTM(model_config).to(device)
    optimiser = torch.optim.Adam(model.parameters(), lr=train_config.learning_rate)
    loss_function = nn.CrossEntropyLoss()
    generator = torch.Generator().manual_seed(train_config.seed)
    inputs_tensor = torch.from_numpy(train_inputs)
    labels_tensor = torch.from_numpy(train.label.astype(np.int64))
    batches = math.ceil(len(train) / train_config.batch_size)

    history: list[EpochRecord] = []
    best_state, best_loss, stale = None, math.inf, 0
    stopped_early = cancelled = False
    for epoch in range(1, train_config.epochs + 1):
        started = time.perf_counter()
        model.train()
        order = torch.randperm(len(train), generator=generator)
        total_loss, correct = 0.0, 0
        for batch_index in range(batches):
            rows = order[batch_index * train_config.batch_size : (batch_index + 1) * train_config.batch_size]
            if len(rows) < 2 and len(train) > 1:
                continue  # batch norm cannot train on a single window
            inputs, labels = inputs_tensor[rows].to(device), labels_tensor[rows].to(device)
            optimiser.zero_grad()
            logits = model(inputs)
            loss = loss_function(logits, labels)
            if model_config.l2 > 0:
                loss = loss + model.l2_penalty()
            loss.backward()
            optimiser.step()
            total_loss += float(loss.detach()) * len(rows)
            correct += int((logits.argmax(dim=1) == labels).sum())
            if on_batch is not None:
                on_batch(epoch, batch_index + 1, batches)
        val_loss = val_accuracy = None
        if len(val):
            val_loss, val_accuracy = _evaluate(model, val_inputs, val.label, device)
        record = EpochRecord(epoch, total_loss / len(train), correct / len(train), val_loss, val_accuracy, time.perf_counter() - started)
        history.append(record)
        if on_epoch is not None and on_epoch(record, train_config.epochs) is False:
            cancelled = True
            break
        if train_config.patience is not None and val_loss is not None:
            if val_loss < best_loss - 1e-6:
                best_loss, stale = val_loss, 0
                best_state = {name: tensor.detach().clone() for name, tensor in model.state_dict().items()}
            else:
                stale += 1
                if stale >= train_config.patience:
                    stopped_early = True
                    break
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()
    return TrainedModel(model=model.cpu(), standardiser=standardiser, history=history, stopped_early=stopped_early, cancelled=cancelled)
