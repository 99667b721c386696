"""Tables and figures of the Models page (plain dicts and DataFrames; no Streamlit here)."""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from intent_core.model.features import MANEUVER_CLASSES


def epoch_tick_step(epochs: int) -> int:
    """Whole-epoch ticks, about ten of them at most (never epoch 1.2)."""
    return max(1, math.ceil(epochs / 10))


def history_figure(history: list[dict[str, Any]]) -> dict[str, Any]:
    """Loss and accuracy per epoch, train and validation, on two y axes."""
    epochs = [record["epoch"] for record in history]
    traces = []
    for key, name, axis, dash in (
        ("train_loss", "train loss", "y", "solid"),
        ("val_loss", "val loss", "y", "dash"),
        ("train_accuracy", "train accuracy", "y2", "solid"),
        ("val_accuracy", "val accuracy", "y2", "dash"),
    ):
        values = [record.get(key) for record in history]
        if any(v is not None for v in values):
            traces.append({"type": "scatter", "x": epochs, "y": values, "name": name, "yaxis": axis, "line": {"dash": dash}})
    return {
        "data": traces,
        "layout": {
            "height": 300,
            "margin": {"l": 50, "r": 50, "t": 20, "b": 40},
            "xaxis": {"title": {"text": "epoch"}, "tickformat": "d", "dtick": epoch_tick_step(len(epochs)), "tick0": 1},
            "yaxis": {"title": {"text": "loss"}},
            "yaxis2": {"title": {"text": "accuracy"}, "overlaying": "y", "side": "right", "range": [0, 1.02]},
            "legend": {"orientation": "h", "y": -0.25},
        },
    }


def metrics_table(sections: dict[str, dict[str, Any]]) -> pd.DataFrame:
    """One row per named metrics block (model, baselines): accuracy, macro P/R/F1, loss, n."""
    rows = []
    for name, metrics in sections.items():
        rows.append({"": name, **{key: metrics.get(key) for key in ("accuracy", "macro_f1", "precision", "recall", "loss", "n")}})
    return pd.DataFrame(rows).set_index("")


def per_class_table(metrics: dict[str, Any]) -> pd.DataFrame:
    """Precision, recall, F1 and support per maneuver."""
    return pd.DataFrame(metrics["per_class"]).T[["precision", "recall", "f1", "support"]]


def confusion_figure(metrics: dict[str, Any]) -> dict[str, Any]:
    """The confusion matrix as a heatmap (rows true, columns predicted)."""
    confusion = metrics["confusion"]
    return {
        "data": [
            {
                "type": "heatmap",
                "z": confusion,
                "x": list(MANEUVER_CLASSES),
                "y": list(MANEUVER_CLASSES),
                "colorscale": "Blues",
                "text": confusion,
                "texttemplate": "%{text}",
                "showscale": False,
                "hovertemplate": "true %{y}, predicted %{x}: %{z}<extra></extra>",
            }
        ],
        "layout": {
            "height": 300,
            "margin": {"l": 70, "r": 10, "t": 10, "b": 50},
            "xaxis": {"title": {"text": "predicted"}},
            "yaxis": {"title": {"text": "true"}, "autorange": "reversed"},
        },
    }


def earliness_figure(curves: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """Accuracy against time-to-event, one line per named model or baseline."""
    traces = []
    for name, bins in curves.items():
        filled = [b for b in bins if b["n"]]
        labels = [f"{b['from_s']:g}–{b['to_s']:g} s" if b["to_s"] is not None else f"> {b['from_s']:g} s" for b in filled]
        traces.append(
            {
                "type": "scatter",
                "mode": "lines+markers",
                "x": labels,
                "y": [b["accuracy"] for b in filled],
                "name": name,
                "text": [f"n = {b['n']}" for b in filled],
                "hovertemplate": "%{x}: %{y:.3f} (%{text})<extra>" + name + "</extra>",
            }
        )
    return {
        "data": traces,
        "layout": {
            "height": 300,
            "margin": {"l": 50, "r": 10, "t": 10, "b": 60},
            "xaxis": {"title": {"text": "time from the window's end to the event"}},
            "yaxis": {"title": {"text": "accuracy"}, "range": [0, 1.02]},
            "legend": {"orientation": "h", "y": -0.35},
        },
    }
