"""Training of the intention LSTM (settings: :class:`~intent_core.model.settings.TrainConfig`).

Adam, cross-entropy (softmax inside), batch 32 and 50 epochs by default, optional early stopping
on the validation loss or macro F1 (best weights restored) and an optional cosine learning-rate
schedule. Seeded and deterministic on the CPU at a given
thread count (each epoch measures which count trains faster: :class:`ThreadChooser`); CUDA is
used when present unless a device is given.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import torch
from torch import nn

from intent_core.errors import IntentError
from intent_core.model.metrics import NEAR_EVENT_S
from intent_core.model.network import IntentLSTM, ModelConfig, predict_proba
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
    threads: int | None = None
    """The intra-op threads the epoch trained on after its probe (see :class:`ThreadChooser`)."""


TRAIN_THREADS_ENV: Final[str] = "INTENT_TRAIN_THREADS"
"""Environment variable that pins training's thread count (a bit-repeatable seeded run)."""
THREAD_PROBE_BATCHES: Final[int] = 3
"""Batches timed at each thread count at the start of every epoch (interleaved; the median counts)."""


@dataclass
class ThreadChooser:
    """Picks torch's intra-op thread count for training by measuring, not from the core count.

    Beside one busy process two threads on two cores can train at a tenth of one thread's rate (a
    thread that loses its core stalls the other at every synchronisation), idle they are faster.
    Which holds changes while a run goes on, so every epoch starts with a probe: its first batches
    run alternately at each candidate count (they are real training steps, nothing is wasted), and
    the rest of the epoch runs at the count whose median batch took least.

    The price: torch's CPU kernels round differently at different counts, so a seeded run is
    repeatable to the last bit only at a pinned count. ``INTENT_TRAIN_THREADS=N`` pins it (no
    probe); a sweep's runs on one thread each never probe either."""

    candidates: tuple[int, ...]
    probe_batches: int = THREAD_PROBE_BATCHES
    chosen: int = 0
    _times: dict[int, list[float]] = field(default_factory=dict)

    @classmethod
    def for_this_process(cls) -> ThreadChooser:
        """One thread against what the process was given (the policy in :mod:`intent_core.threads`),
        or the count ``INTENT_TRAIN_THREADS`` pins."""
        pinned = os.environ.get(TRAIN_THREADS_ENV, "").strip()
        if pinned:
            if not pinned.isdigit() or int(pinned) < 1:
                raise IntentError(f"{TRAIN_THREADS_ENV}={pinned!r}: expected a whole number of threads, 1 or more.")
            torch.set_num_threads(int(pinned))
            return cls(candidates=(int(pinned),), chosen=int(pinned))
        given = torch.get_num_threads()
        return cls(candidates=(given, 1) if given > 1 else (1,), chosen=given)

    def probing(self, batch_index: int) -> int | None:
        """The count batch ``batch_index`` of an epoch must run at while probing, else None."""
        if len(self.candidates) == 1 or batch_index >= self.probe_batches * len(self.candidates):
            return None
        return self.candidates[batch_index % len(self.candidates)]

    def start_epoch(self) -> None:
        """Forget the last epoch's times: the machine's load may have changed."""
        self._times = {count: [] for count in self.candidates}

    def record(self, threads: int, seconds: float) -> None:
        """One probe batch's time at ``threads``."""
        self._times[threads].append(seconds)

    def choose(self) -> int:
        """The count of the fastest median probe batch (kept when a count has no time)."""
        timed = {count: statistics.median(times) for count, times in self._times.items() if times}
        if len(timed) == len(self.candidates) and timed:
            self.chosen = min(timed, key=lambda count: (timed[count], -count))
        return self.chosen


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


def near_event_weights(time_to_event_s: np.ndarray, near_event_weight: float) -> torch.Tensor | None:
    """(N,) loss weights of training windows: ``near_event_weight`` for a window ending within
    NEAR_EVENT_S of its event, 1 for the rest (and for one whose event is unknown); None at 1.

    A window far from the junction of a driver who gives no sign yet is a coin toss the network
    can only learn by heart; the windows near the event are where the cues are (#28)."""
    if near_event_weight == 1.0:
        return None
    before = np.nan_to_num(np.asarray(time_to_event_s, dtype=np.float64), nan=np.inf)
    return torch.from_numpy(np.where(before <= NEAR_EVENT_S, near_event_weight, 1.0).astype(np.float32))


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
    choose_threads: bool = True,
    targets: np.ndarray | None = None,
) -> TrainedModel:
    """Fit the standardiser on ``train`` (already balanced), then train; ``val`` may be empty.
    With ``choose_threads`` each epoch measures its thread count (:class:`ThreadChooser`); without,
    it trains at the process's count (what a benchmark compares against). ``targets`` (N, classes),
    class probabilities per training window (model/distill.py), replace its one-hot labels in the
    loss; validation and early stopping keep the true labels."""
    if len(train) == 0:
        raise ValueError("No training windows: the training recordings have no labelled straight/left/right tracks.")
    if targets is not None and targets.shape != (len(train), model_config.num_classes):
        raise ValueError(
            f"targets have shape {targets.shape}; expected ({len(train)}, {model_config.num_classes}), one row per training window"
        )
    seed_everything(train_config.seed)
    device = resolve_device(train_config.device)
    standardiser = Standardiser.fit(
        train.features, train_config.normalisation, raw_columns=model_config.mask_inputs, bins=model_config.input_bins
    )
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
    window_weight = near_event_weights(train.time_to_event_s, train_config.near_event_weight)
    # Unweighted windows keep the mean reduction, so a run without the weight is what it was to the bit.
    loss_function = nn.CrossEntropyLoss(
        weight=weight.to(device) if weight is not None else None, reduction="mean" if window_weight is None else "none"
    )
    generator = torch.Generator().manual_seed(train_config.seed)
    inputs_tensor = torch.from_numpy(train_inputs)
    labels_tensor = torch.from_numpy(train.label.astype(np.int64))
    # CrossEntropyLoss takes class indices or, as here, class probabilities.
    targets_tensor = labels_tensor if targets is None else torch.from_numpy(targets.astype(np.float32))
    batches = math.ceil(len(train) / train_config.batch_size)

    history: list[EpochRecord] = []
    best_state, best_loss, stale = None, math.inf, 0
    stopped_early = cancelled = False
    process_threads = torch.get_num_threads()
    measure = choose_threads and device.type == "cpu"
    chooser = ThreadChooser.for_this_process() if measure else ThreadChooser(candidates=(process_threads,), chosen=process_threads)
    for epoch in range(1, train_config.epochs + 1):
        started = time.perf_counter()
        model.train()
        order = torch.randperm(len(train), generator=generator)
        total_loss, correct = 0.0, 0
        chooser.start_epoch()
        for batch_index in range(batches):
            rows = order[batch_index * train_config.batch_size : (batch_index + 1) * train_config.batch_size]
            if len(rows) < 2 and len(train) > 1:
                continue  # batch norm cannot train on a single window
            probe = chooser.probing(batch_index)
            if probe is not None:
                torch.set_num_threads(probe)
                batch_started = time.perf_counter()
            elif batch_index == chooser.probe_batches * len(chooser.candidates):
                torch.set_num_threads(chooser.choose())
            inputs, labels = inputs_tensor[rows].to(device), labels_tensor[rows].to(device)
            optimiser.zero_grad()
            logits = model(inputs)
            loss = loss_function(logits, targets_tensor[rows].to(device))
            if window_weight is not None:
                weights = window_weight[rows].to(device)
                loss = (loss * weights).sum() / weights.sum()
            if model_config.l2 > 0:
                loss = loss + model.l2_penalty()
            loss.backward()
            optimiser.step()
            total_loss += float(loss.detach()) * len(rows)
            correct += int((logits.argmax(dim=1) == labels).sum())
            if probe is not None and not (epoch == 1 and batch_index == 0):  # the very first batch also warms up
                chooser.record(probe, time.perf_counter() - batch_started)
            if on_batch is not None:
                on_batch(epoch, batch_index + 1, batches)
        torch.set_num_threads(chooser.choose())  # also an epoch too short to end its probe
        if scheduler is not None:
            scheduler.step()
        val_loss = val_accuracy = val_macro_f1 = None
        if len(val):
            val_loss, val_accuracy, val_macro_f1 = _evaluate(model, val_inputs, val.label, device)
        record = EpochRecord(
            epoch,
            total_loss / len(train),
            correct / len(train),
            val_loss,
            val_accuracy,
            time.perf_counter() - started,
            val_macro_f1,
            threads=chooser.chosen,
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
    torch.set_num_threads(process_threads)  # the process's own count again (a pin, too, holds only for training)
    model.eval()
    return TrainedModel(model=model.cpu(), standardiser=standardiser, history=history, stopped_early=stopped_early, cancelled=cancelled)


__all__ = [
    "BatchCallback",
    "EpochCallback",
    "EpochRecord",
    "ThreadChooser",
    "TrainedModel",
    "near_event_weights",
    "resolve_device",
    "seed_everything",
    "train_model",
]
