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
from intent_core.model_settings import MONITOR_VAL_LOSS, MONITORS, SCHEDULE_COSINE, SCHEDULE_NONE, SCHEDULES
from intent_core.windows import SPLIT_BY_TRACK, SPLITS, Standardiser, WindowSet

PREDICT_BATCH: Final[int] = 1024
MAX_ENSEMBLE: Final[int] = 8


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
    class_weights: bool = False
    """Weight the loss by inverse class frequency (instead of, or beside, undersampling)."""
    monitor: str = MONITOR_VAL_LOSS
    """What early stopping and the restored best epoch follow: val_loss or val_macro_f1."""
    lr_schedule: str = SCHEDULE_NONE
    """none (constant, the paper) or cosine (annealed to 0 over the epochs)."""
    ensemble: int = 1
    """Train this many models, with seeds seed, seed + 1, ... (each its own train/val split), and
    average their probabilities."""

    def __post_init__(self) -> None:
        if not 1 <= self.ensemble <= MAX_ENSEMBLE:
            raise ValueError(f"ensemble must be 1 to {MAX_ENSEMBLE} models, got {self.ensemble}")
        if self.monitor not in MONITORS:
            raise ValueError(f"monitor must be one of {', '.join(MONITORS)}, got {self.monitor!r}")
        if self.lr_schedule not in SCHEDULES:
            raise ValueError(f"lr_schedule must be one of {', '.join(SCHEDULES)}, got {self.lr_schedule!r}")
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
    val_macro_f1: float | None = None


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


def _evaluate(model: IntentLSTM, inputs: np.ndarray, labels: np.ndarray, device: torch.device) -> tuple[float, float, float]:
    """Loss, accuracy and macro-F1 (over the classes present) of standardised windows."""
    from intent_core.metrics import classification_metrics

    metrics = classification_metrics(labels, predict_proba(model, inputs, device))
    return float(metrics["loss"]), float(metrics["accuracy"]), float(metrics["macro_f1"] or 0.0)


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
