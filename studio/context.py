"""The app's shared sidebar and cached loaders. Every page calls :func:`sidebar` first."""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import streamlit as st

from intent_core.data import RecordingSource, find_recordings, get_adapter
from intent_core.errors import IntentError
from intent_core.intent_model import IntentModel
from intent_core.labelling import LabelResult, label_recording
from intent_core.model import CONFIG_FILE
from intent_core.playback import PlaybackScene
from intent_core.roadmap import Roadmap, find_roadmap_path
from intent_core.workspace import SAMPLE_DATA_DIR, SHIPPED_MODELS_DIR, cache_dir, workspace_dir

MODELS_SUBDIR = "models"
PLAYBACK_PAGE = "pages/playback.py"


def data_dir_from_argv(argv: list[str]) -> Path:
    """The ``--data DIR`` given after ``--`` to ``streamlit run``; the bundled sample otherwise."""
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--data", type=Path, default=SAMPLE_DATA_DIR)
    known, _ = parser.parse_known_args(argv)
    return known.data


@dataclass(frozen=True)
class StudioContext:
    data_dir: Path
    workspace: Path
    source: RecordingSource | None
    annotator: str
    recordings: pd.DataFrame


def _mtime(path: Path | None) -> float:
    return path.stat().st_mtime if path is not None and path.exists() else 0.0


@st.cache_data(show_spinner=False)
def recording_list(folder: str) -> tuple[pd.DataFrame, list[str]]:
    """One row per recording (from its small meta file only), and one message per unreadable one."""
    rows, problems = [], []
    adapter = get_adapter()
    for source in find_recordings(folder):
        try:
            meta = adapter.read_meta(source)
        except IntentError as error:
            problems.append(f"Recording {source.key}: {error}")
            continue
        rows.append({"key": source.key, "recordingId": meta.recording_id, "location": meta.location_id, "duration_s": meta.duration_s})
    return pd.DataFrame(rows, columns=["key", "recordingId", "location", "duration_s"]), problems


def _format_recording(row: pd.Series) -> str:
    duration = row["duration_s"]
    length = f"{int(duration // 60)}:{int(duration % 60):02d}" if duration == duration else "?"
    return f"{row['key']} · location {row['location']} · {length}"


def _restore(key: str, default: object) -> None:
    """Widgets are per page, so their state is dropped on a page switch: keep a copy under
    another key and give it back to the widget on every page."""
    state = st.session_state
    state.setdefault(f"_kept_{key}", default)
    state[key] = state[f"_kept_{key}"]


def _keep(key: str) -> None:
    st.session_state[f"_kept_{key}"] = st.session_state[key]


def sidebar() -> StudioContext:
    """Data folder, recording and annotator; remembered for the browser session, across pages."""
    state = st.session_state
    _restore("data_dir", str(data_dir_from_argv(sys.argv[1:])))
    _restore("annotator", "")
    recordings = pd.DataFrame(columns=["key", "recordingId", "location", "duration_s"])
    source = None
    with st.sidebar:
        st.text_input(
            "Data folder",
            key="data_dir",
            on_change=_keep,
            args=("data_dir",),
            help="A folder of inD recordings (XX_tracks.csv, XX_tracksMeta.csv, ...).",
        )
        data_dir = Path(state["data_dir"]).expanduser()
        problems: list[str] = []
        try:
            recordings, problems = recording_list(str(data_dir))
        except IntentError as error:
            st.error(str(error))
        for problem in problems:
            st.warning(problem)
        if not recordings.empty:
            keys = recordings["key"].tolist()
            _restore("recording_key", keys[0])
            if state["recording_key"] not in keys:
                state["recording_key"] = state["_kept_recording_key"] = keys[0]
            labels = {row["key"]: _format_recording(row) for _, row in recordings.iterrows()}
            key = st.selectbox("Recording", keys, key="recording_key", format_func=labels.get, on_change=_keep, args=("recording_key",))
            source = next(s for s in find_recordings(data_dir) if s.key == key)
        st.text_input(
            "Annotator",
            key="annotator",
            placeholder="your name",
            on_change=_keep,
            args=("annotator",),
            help="Stored with every label decision you make.",
        )
    return StudioContext(
        data_dir=data_dir, workspace=workspace_dir(), source=source, annotator=state["annotator"].strip(), recordings=recordings
    )


def page_recording(missing_message: str) -> tuple[StudioContext, object]:
    """The sidebar and the chosen recording, or a message in the page and a stop: no recording
    in the folder gives ``missing_message`` (with ``{data_dir}`` filled in), a broken one its
    one-sentence error."""
    ctx = sidebar()
    if ctx.source is None:
        st.info(missing_message.format(data_dir=ctx.data_dir))
        st.stop()
    try:
        recording = load_recording_cached(ctx.source)
    except IntentError as error:
        st.error(str(error))
        st.stop()
    for warning in recording.warnings:
        st.warning(warning)
    return ctx, recording


@st.cache_resource(show_spinner="Loading recording…", max_entries=4)
def _load(folder: str, key: str, fingerprint: tuple) -> object:
    source = next(s for s in find_recordings(folder) if s.key == key)
    return get_adapter().load(source, cache_dir())


def load_recording_cached(source: RecordingSource):
    """The recording, cached while its files stay unchanged."""
    fingerprint = tuple((kind, _mtime(path), path.stat().st_size if path.exists() else -1) for kind, path in sorted(source.files.items()))
    return _load(str(source.folder), source.key, fingerprint)


def roadmap_path_for(location_id: int, data_dir: Path) -> Path | None:
    return find_roadmap_path(location_id, data_dir, workspace_dir())


@st.cache_resource(show_spinner="Labelling…", max_entries=8)
def _labels(folder: str, key: str, fingerprint: tuple, roadmap_path: str, roadmap_mtime: float) -> LabelResult:
    recording = _load(folder, key, fingerprint)
    return label_recording(recording, Roadmap.load(roadmap_path))


def labels_cached(source: RecordingSource, roadmap_path: Path) -> LabelResult:
    fingerprint = tuple((kind, _mtime(path), path.stat().st_size if path.exists() else -1) for kind, path in sorted(source.files.items()))
    return _labels(str(source.folder), source.key, fingerprint, str(roadmap_path), _mtime(roadmap_path))


@st.cache_resource(show_spinner=False, max_entries=8)
def _scene(_recording, scene_key: tuple, _labels_result: LabelResult | None) -> PlaybackScene:
    if _labels_result is None:
        return PlaybackScene(_recording)
    excluded = _labels_result.labels.set_index("trackId")["excluded"]
    return PlaybackScene(_recording, roads=_labels_result.roads.road.astype(str).to_numpy(), excluded=excluded)


def scene_cached(recording, labels: LabelResult | None, roadmap_path: Path | None) -> PlaybackScene:
    key = (str(recording.source_dir), recording.recording_id, str(roadmap_path), _mtime(roadmap_path), id(labels))
    return _scene(recording, key, labels)


def model_dirs() -> list[Path]:
    """Model folders: the shipped ones, then the workspace's (newest first)."""
    found = sorted((p.parent for p in SHIPPED_MODELS_DIR.glob(f"*/{CONFIG_FILE}")), key=lambda p: p.name)
    trained = sorted((p.parent for p in (workspace_dir() / MODELS_SUBDIR).glob(f"*/{CONFIG_FILE}")), key=_mtime, reverse=True)
    return found + trained


@st.cache_resource(show_spinner="Loading model…", max_entries=4)
def _model(folder: str, mtime: float) -> IntentModel:
    return IntentModel.load(folder)


def load_model_cached(folder: Path) -> IntentModel:
    return _model(str(folder), _mtime(folder / "weights.safetensors"))


@st.cache_resource(show_spinner=False, max_entries=4)
def _predictor(_model_object: IntentModel, _recording, key: tuple, _excluded: pd.Series | None):
    return _model_object.predictor(_recording, _excluded)


def predictor_cached(model: IntentModel, model_dir: Path, recording, labels: LabelResult | None):
    excluded = labels.labels.set_index("trackId")["excluded"] if labels is not None else None
    key = (str(model_dir), _mtime(model_dir / "weights.safetensors"), str(recording.source_dir), recording.recording_id, id(labels))
    return _predictor(model, recording, key, excluded)
