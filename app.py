"""INTENT Studio: Streamlit entry point.

Run ``streamlit run app.py`` for the bundled sample, or ``streamlit run app.py -- --data DIR``
for any folder of inD recordings. The pages only draw; all work is done by ``intent_core``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd
import streamlit as st

from intent_core.data import find_recordings, get_adapter
from intent_core.errors import IntentError
from intent_core.workspace import SAMPLE_DATA_DIR, cache_dir


def data_dir_from_argv(argv: list[str]) -> Path:
    """The ``--data DIR`` passed after ``--`` to ``streamlit run``; the bundled sample otherwise."""
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--data", type=Path, default=SAMPLE_DATA_DIR)
    known, _ = parser.parse_known_args(argv)
    return known.data


@st.cache_data(show_spinner="Reading recordings…")
def recording_summaries(folder: str) -> tuple[pd.DataFrame, list[str]]:
    """One row per valid recording, and one error sentence per invalid one."""
    adapter = get_adapter()
    rows, errors = [], []
    for source in find_recordings(folder):
        try:
            recording = adapter.load(source, cache_dir())
        except IntentError as error:
            errors.append(f"Recording {source.key}: {error}")
            continue
        counts = recording.class_counts()
        rows.append(
            {
                "recording": source.key,
                "location": recording.location_id,
                "duration (s)": round(recording.duration_s, 1),
                "frames": recording.num_frames,
                "tracks": len(recording.tracks_meta),
                **{name: counts.get(name, 0) for name in ("car", "truck_bus", "pedestrian", "bicycle")},
                "background": recording.background_path is not None,
            }
        )
    return pd.DataFrame(rows), errors


def main() -> None:
    st.set_page_config(page_title="INTENT Studio", layout="wide")
    data_dir = st.session_state.setdefault("data_dir", str(data_dir_from_argv(sys.argv[1:])))
    with st.sidebar:
        st.header("INTENT Studio")
        data_dir = st.text_input("Data folder", value=data_dir, help="A folder of inD recordings (XX_tracks.csv, ...)")
        st.session_state["data_dir"] = data_dir
    st.title("Recordings")
    st.caption(f"Data folder: `{data_dir}`")
    try:
        summaries, errors = recording_summaries(data_dir)
    except IntentError as error:
        st.error(str(error))
        return
    for message in errors:
        st.error(message)
    if not summaries.empty:
        st.dataframe(summaries, hide_index=True, width="stretch")


main()
