"""The paper's published test results (tables 1 and 2), to show beside ours. Labelled as the
paper's: they come from the real inD data with the paper's leaky random window split."""

from __future__ import annotations

from typing import Final

PAPER_METRICS: Final[tuple[str, ...]] = ("accuracy", "precision", "recall", "f1", "loss")

PAPER_EXPERIMENT_1: Final[dict[str, dict[str, float]]] = {
    "features_5": {"accuracy": 0.8264, "precision": 0.8268, "recall": 0.8264, "f1": 0.8254, "loss": 0.5811},
    "features_7": {"accuracy": 0.87, "precision": 0.8705, "recall": 0.8700, "f1": 0.8698, "loss": 0.7418},
    "features_11": {"accuracy": 0.9151, "precision": 0.9151, "recall": 0.9146, "f1": 0.9150, "loss": 0.7214},
    "features_13": {"accuracy": 0.8288, "precision": 0.8331, "recall": 0.8278, "f1": 0.8294, "loss": 1.4496},
}

PAPER_EXPERIMENT_2: Final[dict[str, dict[str, float]]] = {
    "base": {"accuracy": 0.9151, "precision": 0.9151, "recall": 0.9146, "f1": 0.9150, "loss": 0.7214},
    "regularisation": {"accuracy": 0.9146, "precision": 0.9160, "recall": 0.9146, "f1": 0.9142, "loss": 0.5267},
    "bidirectional": {"accuracy": 0.8443, "precision": 0.8457, "recall": 0.8429, "f1": 0.8438, "loss": 0.9669},
    "window_25": {"accuracy": 0.8923, "precision": 0.8941, "recall": 0.8923, "f1": 0.8930, "loss": 0.6291},
    "layers_2": {"accuracy": 0.8909, "precision": 0.8917, "recall": 0.8904, "f1": 0.8906, "loss": 1.8022},
    "layers_4": {"accuracy": 0.8555, "precision": 0.8570, "recall": 0.8545, "f1": 0.8554, "loss": 0.9263},
    "lr_0.01": {"accuracy": 0.5587, "precision": 0.5650, "recall": 0.5291, "f1": 0.5246, "loss": 40604.2773},
    "horizon_1.5": {"accuracy": 0.8749, "precision": 0.8766, "recall": 0.8715, "f1": 0.8746, "loss": 1.1998},
}
"""The paper reports sigmoid and tanh only in words: both slightly (at most 1 point) below relu."""
