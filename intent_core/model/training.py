"""Training of the intention LSTM (settings: :class:`~intent_core.model.settings.TrainConfig`).

Adam, cross-entropy (softmax inside), batch 32 and 50 epochs by default, optional early stopping
on the validation loss (best weights restored). Seeded and deterministic on the CPU; CUDA is used
when present unless a device is given.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from intent_core.model.inference import predict_proba
from intent_core.model.network import IntentLSTM, ModelConfig
from intent_core.model.settings import MONITOR_VAL_LOSS, SCHEDULE_COSINE, TrainConfig
from intent_core.model.windows import Standardiser, WindowSet


@dataclass
class EpochRecord:
    """One epoch's losses, accuracies and duration."""

    epoch: int
    train_loss: float
    train_accuracy: float
    val_loss: float | None
    val_accuracy: float | None
    seconds: float
    val_macro_f1: float | None = None


EpochCallback = Callable[[EpochRecord, int], bool | None]
"""Called after each epoch with the record and the total epochs; returning False stops training."""
BatchCallback = Callable[[int, int, int], None]
"""Called after each batch with (epoch, batch, batches per epoch)."""


def resolve_device(name: str = "auto") -> torch.device:
    """CUDA when present for ``auto``, else the named device."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def seed_everything(seed: int) -> None:
    """Seed torch and numpy, so training is repeatable on the CPU."""
    torch.manual_seed(seed)
    np.random.seed(seed % (2**32))


def _evaluate(model: IntentLSTM, inputs: np.ndarray, labels: np.ndarray, device: torch.device) -> tuple[float, float, float]:
    """Loss, accuracy and macro-F1 (over the classes present) of standardised windows."""
    from intent_core.model.metrics import classification_metrics

    metrics = classification_metrics(labels, predict_proba(model, inputs, device))
    return float(metrics["loss"]), float(metrics["accuracy"]), float(metrics["macro_f1"] or 0.0)


@dataclass
class TrainedModel:
    """The network and standardiser after training, with its history and how it ended."""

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
    scheduler = (
        torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, T_max=train_config.epochs)
        if train_config.lr_schedule == SCHEDULE_COSINE
        else None
    )
    weight = None
    if train_config.class_weights:
        counts = np.bincount(train.label, minlength=model_config.num_classes).astype(np.float64)
        weight = torch.tensor(np.where(counts > 0, counts.sum() / np.maximum(counts, 1) / (counts > 0).sum(), 0.0), dtype=torch.float32)
    loss_function = nn.CrossEntropyLoss(weight=weight.to(device) if weight is not None else None)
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
        if scheduler is not None:
            scheduler.step()
        val_loss = val_accuracy = val_macro_f1 = None
        if len(val):
            val_loss, val_accuracy, val_macro_f1 = _evaluate(model, val_inputs, val.label, device)
        record = EpochRecord(
            epoch, total_loss / len(train), correct / len(train), val_loss, val_accuracy, time.perf_counter() - started, val_macro_f1
        )
        history.append(record)
        if on_epoch is not None and on_epoch(record, train_config.epochs) is False:
            cancelled = True
            break
        if train_config.patience is not None and val_loss is not None:
            # Lower is better for both: the loss, and minus the macro-F1.
            score = val_loss if train_config.monitor == MONITOR_VAL_LOSS else -float(val_macro_f1 or 0.0)
            if score < best_loss - 1e-6:
                best_loss, stale = score, 0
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


__all__ = [
    "BatchCallback",
    "EpochCallback",
    "EpochRecord",
    "TrainedModel",
    "resolve_device",
    "seed_everything",
    "train_model",
]
