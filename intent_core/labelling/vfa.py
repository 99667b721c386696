"""VFA, the vehicle filtering algorithm (paper II-B): which tracks stay out of the training data.

Pedestrians and bicycles are excluded by their canonical agent type. A vehicle is *stationary* (parked) when, over its
whole track, it never gets further than STATIONARY_MAX_EXTENT_M from its first position and its
mean speed stays below STATIONARY_MAX_SPEED_MPS. A car that waits 30 s at a stop line still drives
into or out of the view, so it travels far more than that and stays in; the mean, unlike the
maximum, is not thrown by a few frames of tracker jitter on a parked car.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import pandas as pd

from intent_core.constants import EXCLUDED_BICYCLE, EXCLUDED_NONE, EXCLUDED_PEDESTRIAN, EXCLUDED_STATIONARY
from intent_core.data.agents import AgentType, agent_type_of_tracks
from intent_core.data.recording import track_runs

STATIONARY_MAX_EXTENT_M: Final[float] = 2.0
STATIONARY_MAX_SPEED_MPS: Final[float] = 1.0


def exclusion_reasons(tracks: pd.DataFrame, tracks_meta: pd.DataFrame) -> pd.Series:
    """The excluded reason of every track in ``tracks_meta``, indexed by trackId ("" = kept).

    ``tracks`` must be sorted by trackId (as loaded recordings are).
    """
    types = agent_type_of_tracks(tracks_meta)
    reasons = pd.Series(EXCLUDED_NONE, index=types.index, name="excluded", dtype=object)
    reasons[types == AgentType.PEDESTRIAN] = EXCLUDED_PEDESTRIAN
    reasons[types == AgentType.BICYCLE] = EXCLUDED_BICYCLE
    if tracks.empty:
        return reasons

    track = tracks["trackId"].to_numpy()
    x, y = tracks["xCenter"].to_numpy(), tracks["yCenter"].to_numpy()
    # Rows are sorted by track: each track is one run, so per-track values come from reduceat.
    starts, ends = track_runs(track)
    lengths = ends - starts + 1
    first_x, first_y = np.repeat(x[starts], lengths), np.repeat(y[starts], lengths)
    extent = np.maximum.reduceat(np.hypot(x - first_x, y - first_y), starts)
    mean_speed = np.add.reduceat(np.hypot(tracks["xVelocity"].to_numpy(), tracks["yVelocity"].to_numpy()), starts) / lengths
    stationary_ids = track[starts][(extent < STATIONARY_MAX_EXTENT_M) & (mean_speed < STATIONARY_MAX_SPEED_MPS)]
    is_vehicle = reasons == EXCLUDED_NONE
    reasons[is_vehicle & reasons.index.isin(stationary_ids)] = EXCLUDED_STATIONARY
    return reasons
