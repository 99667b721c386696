"""Recordings: what is in the data folder, validated."""

from __future__ import annotations

import pandas as pd
import streamlit as st

from intent_core.errors import IntentError
from ui import context
from ui.navigation import ensure_app_navigation

ensure_app_navigation()
st.title("Recordings")
ctx = context.sidebar()
st.caption(f"Data folder: `{ctx.data_dir}`")
if ctx.recordings.empty:
    st.info("No readable recording here. Choose a folder of recordings in the sidebar.")
    st.stop()

rows, errors = [], []
for source_key in ctx.recordings["key"]:
    try:
        recording = context.load_recording_cached(ctx.find_source(source_key), ctx.workspace)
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
            **counts,
            "roadmap": "yes" if ctx.roadmap_path(recording.location_id) else "no",
            "background": recording.background_path is not None,
        }
    )
for message in errors:
    st.error(message)
table = pd.DataFrame(rows)
class_columns = [
    c for c in table.columns if c not in {"recording", "location", "duration (s)", "frames", "tracks", "roadmap", "background"}
]
table[class_columns] = table[class_columns].fillna(0).astype(int)  # a class absent from a recording has 0 tracks
st.dataframe(table, hide_index=True, width="stretch")
