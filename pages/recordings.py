"""Recordings: what is in the data folder, validated."""

from __future__ import annotations

import pandas as pd
import streamlit as st

from intent_core.errors import IntentError
from studio import context
from studio.navigation import ensure_app_navigation

ensure_app_navigation()
st.title("Recordings")
ctx = context.sidebar()
st.caption(f"Data folder: `{ctx.data_dir}`")
if ctx.recordings.empty:
    st.info("No readable recording here. Choose a folder of inD recordings in the sidebar.")
    st.stop()

rows, errors = [], []
for source_key in ctx.recordings["key"]:
    source = next(s for s in context.find_recordings(ctx.data_dir) if s.key == source_key)
    try:
        recording = context.load_recording_cached(source)
    except IntentError as error:
        errors.append(f"Recording {source_key}: {error}")
        continue
    counts = recording.class_counts()
    rows.append(
        {
            "recording": source_key,
            "location": recording.location_id,
            "duration (s)": round(recording.duration_s, 1),
            "frames": recording.num_frames,
            "tracks": len(recording.tracks_meta),
            **{name: counts.get(name, 0) for name in ("car", "truck_bus", "pedestrian", "bicycle")},
            "roadmap": "yes" if context.roadmap_path_for(recording.location_id, ctx.data_dir) else "no",
            "background": recording.background_path is not None,
        }
    )
for message in errors:
    st.error(message)
st.dataframe(pd.DataFrame(rows), hide_index=True, width="stretch")
