"""The canonical agent types every dataset's classes map to.

Labelling (VFA, headings) and playback only ever look at these; each adapter maps its own class
names onto them (inD's ``truck_bus`` is TRUCK_BUS, INTERACTION's ``car`` is CAR, ...).
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import StrEnum
from typing import Final

import numpy as np
import pandas as pd

AGENT_TYPE_COLUMN: Final[str] = "agentType"
"""The tracksMeta column, added by every adapter, holding each track's canonical agent type."""


class AgentType(StrEnum):
    """What kind of road user a track is, whatever the dataset calls it."""

    CAR = "car"
    TRUCK_BUS = "truck_bus"
    VAN = "van"
    MOTORCYCLE = "motorcycle"
    BICYCLE = "bicycle"
    PEDESTRIAN = "pedestrian"
    UNKNOWN = "unknown"


VULNERABLE_TYPES: Final[frozenset[AgentType]] = frozenset({AgentType.PEDESTRIAN, AgentType.BICYCLE})
"""Drawn as dots and never labelled with a maneuver (VFA excludes them)."""
VULNERABLE_VALUES: Final[tuple[str, ...]] = tuple(sorted(t.value for t in VULNERABLE_TYPES))


def agent_types(class_names: pd.Series | np.ndarray, class_map: Mapping[str, AgentType] | None = None) -> np.ndarray:
    """The agent type value (str) of each class name (R,) -> (R,): through ``class_map`` when given,
    else by canonical name; anything unknown is ``unknown``."""
    names = pd.Series(np.asarray(class_names, dtype=object))
    if class_map is None:
        class_map = {t.value: t for t in AgentType}
    mapped = names.map({name: str(agent.value) for name, agent in class_map.items()})
    result: np.ndarray = mapped.fillna(AgentType.UNKNOWN.value).to_numpy(dtype=object)
    return result


def is_vulnerable(types: np.ndarray) -> np.ndarray:
    """Whether each agent type value (R,) is a pedestrian or a bicycle -> (R,) bool."""
    return np.isin(np.asarray(types, dtype=object), VULNERABLE_VALUES)


def agent_type_of_tracks(tracks_meta: pd.DataFrame) -> pd.Series:
    """Each track's agent type value, indexed by trackId: the ``agentType`` column an adapter
    added, else the ``class`` read by canonical name."""
    if AGENT_TYPE_COLUMN in tracks_meta.columns:
        values = tracks_meta[AGENT_TYPE_COLUMN].astype(str).to_numpy(dtype=object)
    else:
        values = agent_types(tracks_meta["class"].astype(str))
    return pd.Series(values, index=tracks_meta["trackId"].to_numpy(), name=AGENT_TYPE_COLUMN)
