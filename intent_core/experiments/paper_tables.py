"""The paper's tables (1 and 2) with its published numbers beside ours, defined once.

The Models page shows these DataFrames and ``results.md`` is written from the very same ones.
The published numbers are labelled as the paper's: they come from the real inD data with the
paper's leaky random window split.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Final

import numpy as np
import pandas as pd

from intent_core.experiments.variants import (
    EXPERIMENT_FEATURES,
    EXPERIMENT_VARIANTS,
    VARIANT_TITLES,
    variants_of,
)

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

PAPER_TABLE_ROWS: Final[tuple[tuple[str, str, str], ...]] = (
    ("Test Accuracy", "test_accuracy", "accuracy"),
    ("Test Precision", "test_precision", "precision"),
    ("Test Recall", "test_recall", "recall"),
    ("Test F1 Score", "test_macro_f1", "f1"),
    ("Test Loss", "test_loss", "loss"),
)
"""Rows of the paper's tables: label, our results column, the paper's metric key."""
BASELINE_TABLE_ROWS: Final[tuple[tuple[str, str], ...]] = (
    ("Trees baseline accuracy", "trees_accuracy"),
    ("Trees baseline macro-F1", "trees_macro_f1"),
    ("Kinematic baseline accuracy", "kinematic_accuracy"),
    ("Majority baseline accuracy", "majority_accuracy"),
)
"""Rows under each of our tables: the baselines on the very windows of each variant."""
EXPERIMENTS: Final[tuple[tuple[str, str, dict[str, dict[str, float]]], ...]] = (
    (EXPERIMENT_FEATURES, "Experiment 1: feature sets", PAPER_EXPERIMENT_1),
    (EXPERIMENT_VARIANTS, "Experiment 2: model variants", PAPER_EXPERIMENT_2),
)
SPLIT_ROWS: Final[dict[str, str]] = {"base": "by track", "random_window_split": "random windows"}
VERSUS_ROWS: Final[dict[str, str]] = {"base": "paper preset", "best": "best preset"}
VERSUS_COLUMNS: Final[tuple[str, ...]] = ("test_accuracy", "test_macro_f1", "trees_accuracy", "kinematic_accuracy", "epochs")
SPLIT_NOTE: Final[str] = "A random window split puts overlapping windows of one track on both sides, so validation flatters the model."

Aggregate = Callable[[pd.Series], object]
"""How the seeds of one variant become one cell: the mean (the page) or "mean ± std" (results.md)."""


def mean_of(values: pd.Series) -> object:
    """The mean over seeds (NaN for none)."""
    return values.dropna().mean()


def mean_and_std(values: pd.Series) -> object:
    """ "mean ± std" over seeds as text; one value alone; "–" for none."""
    values = values.dropna()
    if values.empty:
        return "–"
    if len(values) == 1:
        return f"{values.iloc[0]:.4f}"
    return f"{values.mean():.4f} ± {values.std(ddof=1):.4f}"


def paper_layout_tables(results: pd.DataFrame, experiment: str, aggregate: Aggregate = mean_of) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(ours, the paper's) for one experiment: metrics as rows, variants as columns. Ours adds
    the baselines on each variant's own windows (results written before them have no such rows)."""
    names = variants_of(experiment, results["variant"].tolist())
    paper = next((published for key, _, published in EXPERIMENTS if key == experiment), {})
    rows = [(label, column) for label, column, _ in PAPER_TABLE_ROWS]
    rows += [(label, column) for label, column in BASELINE_TABLE_ROWS if column in results and results[column].notna().any()]
    ours = pd.DataFrame(
        {VARIANT_TITLES[n]: [aggregate(results.loc[results["variant"] == n, column]) for _, column in rows] for n in names},
        index=[label for label, _ in rows],
    )
    # A variant the paper gives no number for (sigmoid, tanh: in words only) is NaN, shown as "–".
    published = pd.DataFrame(
        {VARIANT_TITLES[n]: [float(paper.get(n, {}).get(key, np.nan)) for _, _, key in PAPER_TABLE_ROWS] for n in names},
        index=[label for label, _, _ in PAPER_TABLE_ROWS],
    )
    return ours, published


def split_table(results: pd.DataFrame, aggregate: Aggregate = mean_of) -> pd.DataFrame:
    """Validation against test accuracy for the by-track and the random-window split, with the
    mean gap; empty unless the results hold both."""
    chosen = results[results["variant"].isin(list(SPLIT_ROWS))]
    if chosen["variant"].nunique() < len(SPLIT_ROWS):
        return pd.DataFrame()
    rows = {}
    for name, label in SPLIT_ROWS.items():
        of_variant = chosen[chosen["variant"] == name]
        rows[label] = {
            "val accuracy": aggregate(of_variant["val_accuracy"]),
            "test accuracy": aggregate(of_variant["test_accuracy"]),
            "gap": float((of_variant["val_accuracy"] - of_variant["test_accuracy"]).mean()),
        }
    return pd.DataFrame(rows).T.rename_axis("split")


def best_against_base_table(results: pd.DataFrame, aggregate: Aggregate = mean_of) -> pd.DataFrame:
    """The paper's base model against the best preset, with their baselines (mean over seeds);
    empty unless the results hold both."""
    chosen = results[results["variant"].isin(list(VERSUS_ROWS))]
    if chosen["variant"].nunique() < len(VERSUS_ROWS):
        return pd.DataFrame()
    columns = [c for c in VERSUS_COLUMNS if c in results]
    rows = {label: {c: aggregate(chosen.loc[chosen["variant"] == name, c]) for c in columns} for name, label in VERSUS_ROWS.items()}
    return pd.DataFrame(rows).T.rename_axis("model")


def _markdown(table: pd.DataFrame, corner: str) -> list[str]:
    def text(value: object) -> str:
        if isinstance(value, float):
            return "–" if value != value else f"{value:.4f}"
        return "–" if value is None else str(value)

    lines = [f"| {corner} | " + " | ".join(map(str, table.columns)) + " |", "|---" * (len(table.columns) + 1) + "|"]
    lines += [f"| {index} | " + " | ".join(text(v) for v in row) + " |" for index, row in zip(table.index, table.to_numpy(), strict=True)]
    return lines


def results_markdown(results: pd.DataFrame, *, epochs: int, seeds: int) -> str:
    """Tables 1 and 2 in the paper's layout (metrics as rows, variants as columns), ours first and
    the paper's published numbers below, plus the split comparison and best against base."""
    lines = [f"# Ablation ({epochs} epochs, {seeds} seed{'s' if seeds > 1 else ''}; mean ± std over seeds)", ""]
    for experiment, caption, _ in EXPERIMENTS:
        ours, published = paper_layout_tables(results, experiment, mean_and_std)
        if ours.empty:
            continue
        lines += [f"## {caption}", "", *_markdown(ours, "Metric"), "", "Published in the paper (real inD, random window split):", ""]
        lines += [*_markdown(published, "Metric"), ""]
    split = split_table(results, mean_and_std)
    if not split.empty:
        split["gap"] = [f"{gap:+.4f}" for gap in split["gap"]]
        lines += [
            "## Validation split: by track (ours) against random windows (the paper's)",
            "",
            *_markdown(split, "split"),
            "",
            SPLIT_NOTE,
            "",
        ]
    versus = best_against_base_table(results, mean_and_std)
    if not versus.empty:
        heading = "## The paper's setup against this project's best preset (same windows for each model and its baselines)"
        lines += [heading, "", *_markdown(versus, "model"), ""]
    return "\n".join(lines) + "\n"
