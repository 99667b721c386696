"""Experiments: training and evaluation runs, the ablation's variants and the paper's tables.

- :mod:`runs`: ``DataSpec`` (where recordings and labels come from), ``train_and_evaluate``,
  ``evaluate_model``, and the rules a run must meet (``check_split``, ``check_model_name``).
- :mod:`specs`: the typed specs of background jobs.
- :mod:`variants` and :mod:`ablation`: the paper's experiments 1 and 2 and their sweep.
- :mod:`paper_tables`: the paper's tables, with its published numbers, defined once.
"""

from __future__ import annotations

from intent_core.experiments.runs import (
    DataSpec,
    RunResult,
    check_model_name,
    check_split,
    default_split,
    evaluate_model,
    evaluate_saved,
    model_data_notes,
    train_and_evaluate,
)

__all__ = [
    "DataSpec",
    "RunResult",
    "check_model_name",
    "check_split",
    "default_split",
    "evaluate_model",
    "evaluate_saved",
    "model_data_notes",
    "train_and_evaluate",
]
