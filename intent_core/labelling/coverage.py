"""How well a roadmap covers a recording, and what changes between two roadmaps (road editor)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from intent_core.constants import EXCLUDED_NONE, MANEUVER_UNKNOWN, MOVING_MIN_SPEED_MPS, ROAD_UNKNOWN
from intent_core.labelling.pipeline import LabelResult


@dataclass(frozen=True)
class Coverage:
    """How well a roadmap covers a recording: labels per maneuver, unknown moving rows, tracks without roads."""

    unknown_row_share: float
    """Share of the kept vehicles' moving rows (speed > 1 m/s) that are on no road."""
    without_entry: list[int]
    without_exit: list[int]
    maneuver_counts: dict[str, int]


def is_unknown_road(road: pd.Series) -> np.ndarray:
    """Which rows are on no road, shape (N,). A categorical column is compared by its codes: turning
    millions of categories into strings first costs hundreds of milliseconds for the same answer."""
    if isinstance(road.dtype, pd.CategoricalDtype):
        categories = road.cat.categories
        if ROAD_UNKNOWN not in categories:
            return np.zeros(len(road), dtype=bool)
        return np.asarray(road.cat.codes.to_numpy() == categories.get_loc(ROAD_UNKNOWN))
    return np.asarray(road.astype(str).to_numpy() == ROAD_UNKNOWN)


def coverage(result: LabelResult) -> Coverage:
    """The coverage report of one labelling result."""
    labels = result.labels
    kept = labels[labels["excluded"] == EXCLUDED_NONE]
    tracks = result.recording.tracks
    speed = np.hypot(tracks["xVelocity"].to_numpy(), tracks["yVelocity"].to_numpy())
    moving = (speed > MOVING_MIN_SPEED_MPS) & tracks["trackId"].isin(kept["trackId"]).to_numpy()
    unknown = is_unknown_road(result.roads.road)
    share = float(unknown[moving].mean()) if moving.any() else 0.0
    return Coverage(
        unknown_row_share=share,
        without_entry=[int(t) for t in kept.loc[kept["entryRoad"] == "", "trackId"]],
        without_exit=[int(t) for t in kept.loc[(kept["exitRoad"] == "") | (kept["exitRoad"] == kept["entryRoad"]), "trackId"]],
        maneuver_counts={str(k): int(v) for k, v in kept["maneuver"].value_counts().items()},
    )


def changed_tracks(before: pd.DataFrame, after: pd.DataFrame) -> pd.DataFrame:
    """Tracks whose maneuver or event frame differs between two labels tables of one recording."""
    merged = before[["trackId", "maneuver", "eventFrame"]].merge(
        after[["trackId", "maneuver", "eventFrame"]], on="trackId", suffixes=("_saved", "_now")
    )
    differs = (merged["maneuver_saved"] != merged["maneuver_now"]) | (
        merged["eventFrame_saved"].fillna(-1) != merged["eventFrame_now"].fillna(-1)
    )
    return merged[differs].reset_index(drop=True)


def agreement(reference: pd.DataFrame, candidate: pd.DataFrame) -> float:
    """Share of the reference's kept tracks with a known maneuver that the candidate labels the same."""
    merged = reference.merge(candidate, on="trackId", suffixes=("_ref", "_new"))
    kept = merged[(merged["excluded_ref"] == EXCLUDED_NONE) & (merged["maneuver_ref"] != MANEUVER_UNKNOWN)]
    return float((kept["maneuver_ref"] == kept["maneuver_new"]).mean()) if len(kept) else 1.0
