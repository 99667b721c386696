"""A big recording made by tiling a bundled sample recording (shared by the benchmarks)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from intent_core.data import Recording, load_recording
from intent_core.workspace import SAMPLE_DATA_DIR


def tiled_recording(target_rows: int = 1_000_000, recording_id: int = 1) -> Recording:
    """Sample recording ``recording_id`` repeated with fresh track ids up to ``target_rows`` rows
    (whole tracks, so a little fewer)."""
    base = load_recording(SAMPLE_DATA_DIR, recording_id, use_cache=False)
    copies = int(np.ceil(target_rows / len(base.tracks)))
    id_step = int(base.tracks_meta["trackId"].max()) + 1
    tracks = pd.concat([base.tracks.assign(trackId=base.tracks["trackId"] + k * id_step) for k in range(copies)], ignore_index=True)
    meta = pd.concat([base.tracks_meta.assign(trackId=base.tracks_meta["trackId"] + k * id_step) for k in range(copies)], ignore_index=True)
    tracks = tracks.iloc[:target_rows]
    # Whole tracks only: a track cut at the row limit would disagree with its tracksMeta row.
    rows_per_track = tracks["trackId"].value_counts()
    whole = meta.loc[meta["trackId"].map(rows_per_track).fillna(0).to_numpy() == meta["numFrames"].to_numpy(), "trackId"]
    tracks = tracks[tracks["trackId"].isin(whole)].reset_index(drop=True)
    meta = meta[meta["trackId"].isin(whole)].reset_index(drop=True)
    return Recording(meta=base.meta, tracks_meta=meta, tracks=tracks, background_path=base.background_path)
