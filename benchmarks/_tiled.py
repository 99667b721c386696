"""A big recording made by tiling a bundled sample recording (shared by the benchmarks)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from intent_core.data import Recording, load_recording
from intent_core.workspace import SAMPLE_DATA_DIR


def tiled_recording(target_rows: int = 1_000_000, recording_id: int = 1, concurrent: int | None = None) -> Recording:
    """Sample recording ``recording_id`` repeated with fresh track ids up to ``target_rows`` rows
    (whole tracks, so a little fewer).

    By default every copy plays at once (as dense as the rows make it: about 260 agents a frame
    at 1M rows). With ``concurrent`` k, k copies play at once and the next k follow them in time,
    so the scene keeps k times the sample's density and the recording grows longer instead."""
    base = load_recording(SAMPLE_DATA_DIR, recording_id, use_cache=False)
    copies = int(np.ceil(target_rows / len(base.tracks)))
    id_step = int(base.tracks_meta["trackId"].max()) + 1
    shift = [0 if concurrent is None else (k // concurrent) * base.num_frames for k in range(copies)]
    tracks = pd.concat(
        [base.tracks.assign(trackId=base.tracks["trackId"] + k * id_step, frame=base.tracks["frame"] + shift[k]) for k in range(copies)],
        ignore_index=True,
    )
    meta = pd.concat(
        [
            base.tracks_meta.assign(
                trackId=base.tracks_meta["trackId"] + k * id_step,
                initialFrame=base.tracks_meta["initialFrame"] + shift[k],
                finalFrame=base.tracks_meta["finalFrame"] + shift[k],
            )
            for k in range(copies)
        ],
        ignore_index=True,
    )
    tracks = tracks.iloc[:target_rows]
    # Whole tracks only: a track cut at the row limit would disagree with its tracksMeta row.
    rows_per_track = tracks["trackId"].value_counts()
    whole = meta.loc[meta["trackId"].map(rows_per_track).fillna(0).to_numpy() == meta["numFrames"].to_numpy(), "trackId"]
    tracks = tracks[tracks["trackId"].isin(whole)].reset_index(drop=True)
    meta = meta[meta["trackId"].isin(whole)].reset_index(drop=True)
    if concurrent is not None:
        tracks = tracks.sort_values(["trackId", "frame"], kind="stable").reset_index(drop=True)
    duration_s = (int(tracks["frame"].max()) + 1) / base.meta.frame_rate_hz if len(tracks) else base.meta.duration_s
    recording_meta = dataclasses.replace(base.meta, duration_s=max(duration_s, base.meta.duration_s))
    return Recording(meta=recording_meta, tracks_meta=meta, tracks=tracks, background_path=base.background_path)
