"""GTL, ground-truth labelling (paper II-B): each track's road transition and maneuver.

Per track, the entry road is the first road it occupies alone and the exit road the last one. The
event frame is the first frame of the track's last stretch on the exit road. Stretches are read
over the rows that have a unique road: rows labelled ``unknown`` or with an overlap (``a|b``)
neither start nor break a stretch, so a one-frame flicker to ``unknown`` on the exit road does not
move the event.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import pandas as pd

from intent_core.constants import MANEUVER_UNKNOWN
from intent_core.data.recording import track_runs
from intent_core.labelling.rla import NO_UNIQUE_ROAD, RoadLabels
from intent_core.roadmap import Roadmap

NO_EVENT_FRAME: Final[int] = -1
GTL_COLUMNS: Final[tuple[str, ...]] = ("trackId", "entryRoad", "exitRoad", "maneuver", "eventFrame")


def ground_truth(tracks: pd.DataFrame, roads: RoadLabels, roadmap: Roadmap, track_ids: np.ndarray | None = None) -> pd.DataFrame:
    """GTL for every track of ``tracks`` (sorted by trackId, frame).

    Returns one row per track in ``track_ids`` (default: the tracks present), with columns
    GTL_COLUMNS. Roads are ids ("" when none), eventFrame is NO_EVENT_FRAME when there is none.
    """
    all_ids = np.unique(tracks["trackId"].to_numpy()) if track_ids is None else np.asarray(track_ids)
    on_one_road = roads.unique_road != NO_UNIQUE_ROAD
    track = tracks["trackId"].to_numpy()[on_one_road]
    frame = tracks["frame"].to_numpy()[on_one_road]
    road = roads.unique_road[on_one_road].astype(np.int64)
    if len(track) == 0:
        return _complete(pd.DataFrame(columns=list(GTL_COLUMNS)), all_ids)

    starts, ends = track_runs(track)
    entry, exit_ = road[starts], road[ends]
    # Index of the last row whose road differs from the track's exit road; the exit stretch begins after it.
    exit_per_row = np.repeat(exit_, ends - starts + 1)
    position = np.arange(len(track))
    differs = np.where(road != exit_per_row, position, -1)
    last_different = np.maximum.reduceat(differs, starts)
    stretch_start = np.where(last_different >= starts, last_different + 1, starts)
    event = frame[stretch_start]

    road_ids = np.array(roads.road_ids, dtype=object)
    table = roadmap.maneuver_table().to_numpy()
    maneuver = table[entry, exit_]
    same = entry == exit_
    maneuver = np.where(same, MANEUVER_UNKNOWN, maneuver)
    labelled = pd.DataFrame(
        {
            "trackId": track[starts],
            "entryRoad": road_ids[entry],
            "exitRoad": road_ids[exit_],
            "maneuver": maneuver,
            "eventFrame": np.where(same | (maneuver == MANEUVER_UNKNOWN), NO_EVENT_FRAME, event),
        }
    )
    return _complete(labelled, all_ids)


def _complete(labelled: pd.DataFrame, all_ids: np.ndarray) -> pd.DataFrame:
    """One row per id of ``all_ids``; tracks that never had a unique road get the empty labels."""
    result = pd.DataFrame({"trackId": all_ids}).merge(labelled, on="trackId", how="left")
    result["entryRoad"] = result["entryRoad"].fillna("").astype(object)
    result["exitRoad"] = result["exitRoad"].fillna("").astype(object)
    result["maneuver"] = result["maneuver"].fillna(MANEUVER_UNKNOWN).astype(object)
    result["eventFrame"] = result["eventFrame"].fillna(NO_EVENT_FRAME).astype(np.int64)
    return result[list(GTL_COLUMNS)]
