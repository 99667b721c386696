"""Training: a separable problem learnt, determinism, cancelling and early stopping, the scores of
its own predictions; and its thread choice (the probe's order, the faster count kept, the counts
recorded, a pinned count that repeats a seeded run to the bit)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from intent_core.errors import IntentError
from intent_core.model.network import IntentLSTM, ModelConfig
from intent_core.model.settings import TrainConfig
from intent_core.model.training import TRAIN_THREADS_ENV, ThreadChooser, train_model
from intent_core.model.windows import WindowSet


def _windows(count: int, seed: int = 0) -> WindowSet:
    rng = np.random.default_rng(seed)
    zeros = np.zeros(count, dtype=np.int64)
    label = rng.integers(0, 3, count)
    features = rng.normal(size=(count, 8, 5)).astype(np.float32)
    features[:, :, 0] += label[:, None]  # something to learn
    return WindowSet(features, label, zeros, np.arange(count), zeros, np.full(count, 3.0), zeros, tuple("abcde"))


def test_the_probe_alternates_the_counts_then_keeps_the_faster_median() -> None:
    chooser = ThreadChooser(candidates=(2, 1), probe_batches=3, chosen=2)
    chooser.start_epoch()
    assert [chooser.probing(index) for index in range(8)] == [2, 1, 2, 1, 2, 1, None, None]
    for threads, seconds in [(2, 0.9), (1, 0.2), (2, 0.1), (1, 0.3), (2, 0.8), (1, 0.25)]:
        chooser.record(threads, seconds)
    assert chooser.choose() == 1, "median 0.25 s at one thread against 0.8 s at two"
    chooser.start_epoch()
    for threads, seconds in [(2, 0.1), (1, 0.3), (2, 0.1), (1, 0.3)]:
        chooser.record(threads, seconds)
    assert chooser.choose() == 2, "the next epoch measures again"
    chooser.start_epoch()
    chooser.record(2, 0.1)
    assert chooser.choose() == 2, "a count without a time keeps the last choice"
    single = ThreadChooser(candidates=(1,), chosen=1)
    assert single.probing(0) is None and single.choose() == 1


def test_a_measured_run_records_its_counts_and_gives_the_process_its_count_back() -> None:
    train, val = _windows(256, 1), _windows(64, 2)
    config, settings = ModelConfig(input_size=5, units=8), TrainConfig(epochs=2, batch_size=16, seed=3)
    previous = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        measured = train_model(train, val, config, settings)
        assert torch.get_num_threads() == 2, "the process's own count after training"
        assert len(measured.history) == 2 and all(record.threads in (1, 2) for record in measured.history)
        torch.set_num_threads(1)
        assert [record.threads for record in train_model(train, val, config, settings).history] == [1, 1], "one thread: no probe"
    finally:
        torch.set_num_threads(previous)


def test_a_pinned_count_is_repeatable_to_the_bit_and_a_bad_pin_is_one_sentence(monkeypatch: pytest.MonkeyPatch) -> None:
    train = _windows(200, 4)
    config, settings = ModelConfig(input_size=5, units=16, activation="relu"), TrainConfig(epochs=2, batch_size=32, seed=5)
    previous = torch.get_num_threads()
    monkeypatch.setenv(TRAIN_THREADS_ENV, "2")
    try:
        torch.set_num_threads(1)
        first = train_model(train, _windows(0), config, settings)
        second = train_model(train, _windows(0), config, settings)
        assert [record.threads for record in first.history] == [2, 2], "the pin, not the process's count"
        for name, tensor in first.model.state_dict().items():
            assert torch.equal(tensor, second.model.state_dict()[name]), name
        monkeypatch.setenv(TRAIN_THREADS_ENV, "two")
        with pytest.raises(IntentError, match=r"INTENT_TRAIN_THREADS='two': expected a whole number of threads, 1 or more\."):
            train_model(train, _windows(0), config, settings)
    finally:
        torch.set_num_threads(previous)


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
    settings = TrainConfig(epochs=1, seed=4, balance=False, val_fraction=0.0)
    object.__setattr__(settings, "learning_rate", 1e-30)  # far below the settings' minimum, on purpose: no step moves a weight
    trained = train_model(train, train.subset(np.arange(0)), ModelConfig(input_size=2, layers=1, units=8), settings)
    probabilities = predict_proba(trained.model, trained.standardiser.transform(train.features))
    record = trained.history[0]
    assert record.train_accuracy == pytest.approx(float(np.mean(probabilities.argmax(axis=1) == train.label)), abs=1e-12)
    assert record.train_loss == pytest.approx(float(-np.mean(np.log(probabilities[np.arange(len(train)), train.label]))), rel=1e-4)


def test_windows_near_the_event_outweigh_the_rest_by_the_near_event_weight() -> None:
    """Three far windows for each near one, with the opposite rule: unweighted the network learns
    the far rule, and with the near windows weighted 10 it learns theirs (10 against 3)."""
    from intent_core.model.metrics import NEAR_EVENT_S
    from intent_core.model.network import predict_proba
    from intent_core.model.training import near_event_weights

    rng = np.random.default_rng(0)
    count = 800
    side = rng.integers(0, 2, count)
    features = rng.normal(size=(count, 8, 2)).astype(np.float32) * 0.3
    features[:, :, 0] += np.where(side == 1, 1.0, -1.0)[:, None]
    near = np.arange(count) % 4 == 0
    label = np.where(near, side, 1 - side).astype(np.int64)
    before_s = np.where(near, NEAR_EVENT_S, NEAR_EVENT_S + 0.04)  # the edge counts as near
    zeros = np.zeros(count, dtype=np.int64)
    train = WindowSet(features, label, zeros, np.arange(count), zeros, before_s, zeros, ("a", "b"))
    config = ModelConfig(input_size=2, layers=1, units=8, num_classes=2)

    def near_accuracy(weight: float) -> float:
        settings = TrainConfig(epochs=6, seed=0, learning_rate=0.01, balance=False, val_fraction=0.0, near_event_weight=weight)
        trained = train_model(train, train.subset(np.arange(0)), config, settings)
        predicted = predict_proba(trained.model, trained.standardiser.transform(features)).argmax(axis=1)
        return float(np.mean(predicted[near] == label[near]))

    assert near_accuracy(1.0) < 0.1
    assert near_accuracy(10.0) > 0.9
    weights = near_event_weights(np.array([0.0, NEAR_EVENT_S, NEAR_EVENT_S + 0.01, np.nan]), 4.0)
    assert weights is not None and weights.tolist() == [4.0, 4.0, 1.0, 1.0]
    assert near_event_weights(np.array([0.0]), 1.0) is None
