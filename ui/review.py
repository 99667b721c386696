"""Pure helpers of the Review page: queue filtering, road-label runs, table edits (the model's
predictions are :mod:`intent_core.model.inference`'s)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from intent_core.constants import EXCLUDED_NONE


def filter_queue(
    table: pd.DataFrame,
    *,
    statuses: list[str],
    maneuvers: list[str],
    classes: list[str],
    include_excluded: bool = False,
    flagged_only: bool = False,
    predictions: pd.DataFrame | None = None,
    disagree_only: bool = False,
    max_confidence: float = 1.0,
) -> list[int]:
    """Track ids to review, in order. ``table`` is the store's table of one recording;
    ``predictions`` has trackId, predicted and confidence per track."""
    keep = table["status"].isin(statuses) & table["class"].isin(classes)
    keep &= table["maneuver"].isin(maneuvers) | (table["maneuver"] == "")
    if not include_excluded:
        keep &= table["excluded"] == EXCLUDED_NONE
    if flagged_only:
        keep &= table["needs_review"] == 1
    if predictions is not None and (disagree_only or max_confidence < 1.0):
        merged = table[["track_id", "maneuver"]].merge(predictions, left_on="track_id", right_on="trackId", how="left")
        if disagree_only:
            keep &= (merged["predicted"].notna() & (merged["predicted"] != merged["maneuver"])).to_numpy()
        if max_confidence < 1.0:
            keep &= (merged["confidence"].notna() & (merged["confidence"] <= max_confidence)).to_numpy()
    return [int(t) for t in table.loc[keep, "track_id"]]


def first_undecided(queue: list[int], table: pd.DataFrame) -> int:
    """Where a fresh session (a reload, a new tab) starts in ``queue``: the first track still
    automatic or flagged for another look, else the first track."""
    by_track = table.set_index("track_id")
    for position, track_id in enumerate(queue):
        row = by_track.loc[track_id]
        if row["status"] == "auto" or row["needs_review"] == 1:
            return position
    return 0


def road_runs(roads: np.ndarray, frames: np.ndarray) -> list[tuple[str, int, int]]:
    """Consecutive runs of one road label: (label, first frame, last frame)."""
    if len(roads) == 0:
        return []
    breaks = np.flatnonzero(roads[1:] != roads[:-1]) + 1
    starts = np.concatenate([[0], breaks])
    ends = np.concatenate([breaks, [len(roads)]]) - 1
    return [(str(roads[s]), int(frames[s]), int(frames[e])) for s, e in zip(starts, ends, strict=True)]


def table_edits(
    original: pd.DataFrame, edited: pd.DataFrame, columns: tuple[str, ...] = ("maneuver", "status", "note")
) -> list[dict[str, Any]]:
    """Rows the data editor changed: trackId, the version the edit is based on, and the new values."""
    changes = []
    for (_, before), (_, after) in zip(original.iterrows(), edited.iterrows(), strict=True):
        changed = {column: after[column] for column in columns if before[column] != after[column]}
        if changed:
            changes.append({"track_id": int(before["track_id"]), "version": int(before["version"]), **changed})
    return changes
