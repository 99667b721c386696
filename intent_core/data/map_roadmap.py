"""A location's starting roadmap from the lanelet2 map its dataset keeps (the Roads page's
"Start from the map" and ``roadmap-from-map``): the dataset's adapter finds the map, the maps
package turns it into roads. Here, on the data side, so that the maps never import the data."""

from __future__ import annotations

from pathlib import Path
from typing import Final

import numpy as np

from intent_core.data.agents import AGENT_TYPE_COLUMN, is_vulnerable
from intent_core.data.recording import Recording
from intent_core.data.registry import adapter_for
from intent_core.maps.from_map import HEADING_MARGIN_DEG, roadmap_from_map
from intent_core.roadmap import Roadmap
from intent_core.workspace import Workspace

TRAFFIC_ROW_STEP: Final[int] = 5
"""Every 5th row of a track is enough to tell which junction the traffic crosses (0.2 s at 25 Hz)."""


def traffic_positions(recording: Recording) -> np.ndarray:
    """Where the recording's vehicles (not pedestrians or bicycles) were, every ``TRAFFIC_ROW_STEP``th row, (N, 2)."""
    meta = recording.tracks_meta
    vehicles = meta["trackId"].to_numpy()[~is_vulnerable(meta[AGENT_TYPE_COLUMN].to_numpy())]
    rows = recording.tracks[recording.tracks["trackId"].isin(vehicles)].iloc[::TRAFFIC_ROW_STEP]
    return np.asarray(rows[["xCenter", "yCenter"]].to_numpy(dtype=float))


def location_traffic(
    data_dir: Path | str, location_id: int, *, dataset: str | None = None, workspace: Workspace | None = None
) -> Recording | None:
    """The first recording of ``location_id`` in ``data_dir`` (its traffic picks the junction where
    the map has several), or None when the folder has none of that location."""
    from intent_core.data import load_source

    adapter = adapter_for(data_dir, dataset)
    source = next((s for s in adapter.find_recordings(Path(data_dir)) if adapter.read_meta(s).location_id == location_id), None)
    return load_source(source, workspace) if source is not None else None


def roadmap_for_location(
    data_dir: Path | str,
    location_id: int,
    *,
    dataset: str | None = None,
    map_file: Path | None = None,
    heading_margin_deg: float = HEADING_MARGIN_DEG,
    traffic: Recording | None = None,
) -> tuple[Roadmap, Path]:
    """A starting roadmap of a location from its lanelet2 map (found by the folder's adapter unless
    ``map_file`` is given), and the map file it came from; MapError with one sentence otherwise.

    ``traffic``: a recording of the location, whose vehicles choose the junction where the map has
    several (the one most of them cross)."""
    lanelet_map = adapter_for(data_dir, dataset).load_map(Path(data_dir), location_id, map_file)
    traffic_xy = traffic_positions(traffic) if traffic is not None else None
    return roadmap_from_map(lanelet_map, location_id, heading_margin_deg=heading_margin_deg, traffic_xy=traffic_xy), lanelet_map.path
