"""Training's thread choice: the probe's order, the faster count kept, the counts recorded, and a
pinned count that repeats a seeded run to the bit."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from intent_core.errors import IntentError
from intent_core.model.network import ModelConfig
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
