"""The app's shared sidebar and cached loaders. Every page calls :func:`sidebar` first."""

from __future__ import annotations

import argparse
import hashlib
import logging
import sqlite3
import sys
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Final

import pandas as pd
import streamlit as st

from intent_core.data import Recording, RecordingSource, detect_dataset, find_recordings, get_adapter, load_source
from intent_core.data.cache import file_stats, folder_signature
from intent_core.data.registry import dataset_names
from intent_core.errors import IntentError
from intent_core.labelling import LabelResult
from intent_core.labelling.cache import label_recording_cached
from intent_core.playback import PlaybackScene
from intent_core.roadmap import Roadmap, find_roadmap_path
from intent_core.store import LabelStore
from intent_core.workspace import MODEL_WEIGHTS_FILE, SAMPLE_DATA_DIR, Workspace
from ui import state
from ui.figures import MapBackground, map_background

if TYPE_CHECKING:  # torch is imported once a model is needed, not with every page
    from intent_core.model.checkpoint import IntentModel
    from intent_core.model.inference import FramePredictions, RecordingPredictor

KNOWN_ANNOTATORS_SHOWN: Final[int] = 6
MODEL_WATCH_S: Final[float] = 3.0
"""How often a page with a model list looks for models a job has just written."""
MODEL_POLL_S: Final[float] = 0.25
"""How often a page that drew without its model looks whether the model has loaded."""
MODELS_KEPT: Final[int] = 4
"""Loaded models the server keeps (as the other caches: a few models, each a few MB)."""

AUTO_DATASET = "detect"
SUGGESTED_FOLDER_BUTTON: Final[str] = "data_dir_suggested"
"""The sidebar's button that opens the folder a data folder's error names (a download's ``data/``)."""


def data_dir_from_argv(argv: list[str]) -> Path:
    """The ``--data DIR`` given after ``--`` to ``streamlit run``; the bundled sample otherwise."""
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--data", type=Path, default=SAMPLE_DATA_DIR)
    known, _ = parser.parse_known_args(argv)
    return known.data


@dataclass(frozen=True)
class StudioContext:
    """What the sidebar chose: the data folder and its dataset, the recording, the annotator."""

    data_dir: Path
    workspace: Workspace
    source: RecordingSource | None
    annotator: str
    recordings: pd.DataFrame
    dataset: str | None = None

    @property
    def dataset_name(self) -> str | None:
        """The open recording's dataset (``ind``, ``interaction``, ...), else the one chosen in the sidebar."""
        return self.source.dataset if self.source else self.dataset

    def roadmap_path(self, location_id: int) -> Path | None:
        """The roadmap a location uses: the workspace's, else the data folder's, else none."""
        return find_roadmap_path(location_id, self.data_dir, self.workspace, self.dataset_name)

    def find_source(self, key: str) -> RecordingSource:
        """The data folder's recording with file prefix ``key``."""
        return folder_listing(self.data_dir, self.dataset).source(key)


def _mtime(path: Path | None) -> float:
    return path.stat().st_mtime if path is not None and path.exists() else 0.0


@dataclass(frozen=True)
class FolderListing:
    """What the sidebar shows of a data folder: the dataset detected in it (None when none is),
    its recordings (``sources``, and one row each from its small meta file: key, recordingId,
    location, duration_s), one message per unreadable recording, or the one sentence that says
    why the folder gives none (``error``)."""

    detected: str | None
    sources: tuple[RecordingSource, ...]
    recordings: pd.DataFrame
    problems: tuple[str, ...]
    error: str | None = None
    suggested_folder: str | None = None
    """With ``error``, the folder the user most likely meant (a download's ``data/``), if known."""

    def source(self, key: str) -> RecordingSource:
        """The listed recording with file prefix ``key``."""
        return next(s for s in self.sources if s.key == key)


RECORDING_LIST_COLUMNS: Final[list[str]] = ["key", "recordingId", "location", "duration_s"]


@st.cache_data(show_spinner=False, max_entries=32)
def _folder_listing(folder: str, dataset: str | None, signature_digest: str) -> FolderListing:
    del signature_digest  # the cache's key: the folder as it is now
    try:
        detected: str | None = detect_dataset(folder)
    except (IntentError, ValueError):
        detected = None
    try:
        # The detected name, not None: find_recordings would detect the dataset a second time.
        sources = tuple(find_recordings(folder, dataset or detected))
    except (IntentError, ValueError) as error:
        suggested = getattr(error, "suggested_folder", None)
        empty = pd.DataFrame(columns=RECORDING_LIST_COLUMNS)
        return FolderListing(detected, (), empty, (), str(error), str(suggested) if suggested is not None else None)
    rows, problems = [], []
    for source in sources:
        try:
            meta = get_adapter(source.dataset).read_meta(source)
        except IntentError as error:
            problems.append(f"Recording {source.key}: {error}")
            continue
        rows.append({"key": source.key, "recordingId": meta.recording_id, "location": meta.location_id, "duration_s": meta.duration_s})
    return FolderListing(detected, sources, pd.DataFrame(rows, columns=RECORDING_LIST_COLUMNS), tuple(problems))


def folder_listing(folder: Path | str, dataset: str | None) -> FolderListing:
    """The data folder's :class:`FolderListing` for ``dataset`` (None: the detected one), read
    again only when the folder changed (:func:`~intent_core.data.cache.folder_signature`): a
    recording copied in while the app runs shows up at the next run, and a run of an unchanged
    folder costs a few stats instead of detecting and listing it again (60-80 ms of every run of
    every page on the sample, on 2 cores)."""
    # One string to hash: Streamlit's hasher walks a tuple element by element (5 ms a call here).
    digest = hashlib.sha1(repr(folder_signature(folder)).encode()).hexdigest()
    return _folder_listing(str(folder), dataset, digest)


def recording_list(folder: str, dataset: str | None) -> tuple[pd.DataFrame, list[str]]:
    """One row per recording (from its small meta file only), and one message per unreadable one;
    the folder's one-sentence IntentError when it gives no recordings."""
    listing = folder_listing(folder, dataset)
    if listing.error is not None:
        raise IntentError(listing.error)
    return listing.recordings, list(listing.problems)


def _format_recording(row: pd.Series) -> str:
    duration = row["duration_s"]
    length = f"{int(duration // 60)}:{int(duration % 60):02d}" if duration == duration else "?"
    return f"{row['key']} · location {row['location']} · {length}"


def _dataset_ui(data_dir: Path) -> str | None:
    """The dataset picker: detected from the folder unless the user names one."""
    state.restore(state.DATASET, AUTO_DATASET)
    names = [AUTO_DATASET, *dataset_names()]
    if st.session_state[state.DATASET] not in names:
        state.set_kept(state.DATASET, AUTO_DATASET)
    detected = folder_listing(data_dir, None).detected
    st.selectbox(
        "Dataset", names, key=state.DATASET, on_change=state.keep, args=(state.DATASET,),
        format_func=lambda name: f"detect ({get_adapter(detected).title if detected else 'none found'})" if name == AUTO_DATASET else get_adapter(name).title,
        help="The recordings' format; detected from the folder's files unless you pick one.",
    )  # fmt: skip
    chosen = st.session_state[state.DATASET]
    return None if chosen == AUTO_DATASET else chosen


def _keep_annotator() -> None:
    st.session_state[state.ANNOTATOR] = state.clean_annotator(st.session_state[state.ANNOTATOR])
    state.keep(state.ANNOTATOR)


def _annotator_to_url(name: str) -> None:
    """Keep ``?annotator=`` equal to the name (page links drop query parameters)."""
    name = state.clean_annotator(name)
    if st.query_params.get(state.ANNOTATOR_QUERY_PARAM) != (name or None):
        if name:
            st.query_params[state.ANNOTATOR_QUERY_PARAM] = name
        else:
            st.query_params.pop(state.ANNOTATOR_QUERY_PARAM, None)


def _pick_annotator() -> None:
    picked = st.session_state.get("annotator_known")
    if picked:
        state.set_kept(state.ANNOTATOR, picked)
    st.session_state["annotator_known"] = None


def _known_annotators_ui(workspace: Workspace) -> None:
    """The names already in the label store, one click each (hidden when the name is one of them)."""
    try:
        names = LabelStore(workspace.store_path).annotators() if workspace.store_path.exists() else []
    except (IntentError, OSError, sqlite3.Error):
        return
    others = [name for name in names if name != st.session_state.get(state.ANNOTATOR)][:KNOWN_ANNOTATORS_SHOWN]
    if others:
        st.pills(
            "Known annotators", others, key="annotator_known", on_change=_pick_annotator, label_visibility="collapsed",
            format_func=state.escape_markdown,  # a name is text: ![](http://host/x.png) fetches nothing
        )  # fmt: skip


def sidebar() -> StudioContext:
    """Data folder, dataset, recording and annotator; remembered for the browser session, across pages."""
    session = st.session_state
    state.restore(state.DATA_DIR, str(data_dir_from_argv(sys.argv[1:])))
    # The name lives in the URL too (?annotator=...): a bookmark, a new tab or a refresh keeps it.
    state.restore(state.ANNOTATOR, state.clean_annotator(st.query_params.get(state.ANNOTATOR_QUERY_PARAM, "")))
    source = None
    with st.sidebar:
        st.text_input(
            "Data folder", key=state.DATA_DIR, on_change=state.keep, args=(state.DATA_DIR,),
            help="A folder of recordings: inD (XX_tracks.csv, XX_tracksMeta.csv, ...) or another registered dataset.",
        )  # fmt: skip
        data_dir = Path(session[state.DATA_DIR]).expanduser()
        dataset = _dataset_ui(data_dir)
        listing = folder_listing(data_dir, dataset)
        if listing.error is not None:
            st.error(state.escape_markdown(listing.error))
            if listing.suggested_folder is not None:
                st.button(
                    f"Open {state.escape_markdown(listing.suggested_folder)}", key=SUGGESTED_FOLDER_BUTTON,
                    on_click=state.set_kept, args=(state.DATA_DIR, listing.suggested_folder),
                )  # fmt: skip
        recordings, problems = listing.recordings, listing.problems
        for problem in problems:
            st.warning(problem)
        if not recordings.empty:
            keys = recordings["key"].tolist()
            # A link or a reload names its recording in the address (?recording=07).
            from_url = st.query_params.get(state.RECORDING_QUERY_PARAM)
            state.restore(state.RECORDING, from_url if from_url in keys else keys[0])
            if session[state.RECORDING] not in keys:
                state.set_kept(state.RECORDING, keys[0])
            labels = {row["key"]: _format_recording(row) for _, row in recordings.iterrows()}
            key = st.selectbox(
                "Recording", keys, key=state.RECORDING, format_func=labels.get, on_change=state.keep, args=(state.RECORDING,)
            )
            source = listing.source(key)
        st.text_input(
            "Annotator", key=state.ANNOTATOR, placeholder="your name", on_change=_keep_annotator,
            help="Stored with every label decision you make, and kept in the page's address (bookmark it).",
        )  # fmt: skip
        _known_annotators_ui(Workspace.resolve())
    _annotator_to_url(session[state.ANNOTATOR])
    return StudioContext(
        data_dir=data_dir, workspace=Workspace.resolve(), source=source, annotator=session[state.ANNOTATOR].strip(),
        recordings=recordings, dataset=dataset,
    )  # fmt: skip


def page_recording(missing_message: str) -> tuple[StudioContext, Recording]:
    """The sidebar and the chosen recording, or a message in the page and a stop: no recording
    in the folder gives ``missing_message`` (with ``{data_dir}`` filled in), a broken one its
    one-sentence error."""
    ctx = sidebar()
    if ctx.source is None:
        st.info(missing_message.format(data_dir=ctx.data_dir))
        st.stop()
    try:
        recording = load_recording_cached(ctx.source, ctx.workspace)
    except IntentError as error:
        st.error(state.escape_markdown(error))
        st.stop()
    for warning in recording.warnings:
        st.warning(warning)
    return ctx, recording


def _fingerprint(source: RecordingSource) -> tuple[tuple[str, int, int], ...]:
    """The data cache's file stats as a hashable cache key."""
    return tuple((kind, size, mtime_ns) for kind, (size, mtime_ns) in file_stats(source).items())


@st.cache_resource(show_spinner="Loading recording…", max_entries=4)
def _load(_source: RecordingSource, source_key: tuple[str, str, str], fingerprint: tuple, workspace_root: str) -> Recording:
    return load_source(_source, Workspace(Path(workspace_root)))


def load_recording_cached(source: RecordingSource, workspace: Workspace) -> Recording:
    """The recording, cached while its files stay unchanged."""
    return _load(source, (source.dataset, str(source.folder), source.key), _fingerprint(source), str(workspace.root))


@st.cache_resource(show_spinner="Labelling…", max_entries=8)
def _labels(
    _recording: Recording, _source: RecordingSource, recording_key: tuple, roadmap_path: str, roadmap_mtime: float, cache_dir: str
) -> LabelResult:
    return label_recording_cached(_recording, _source, Path(roadmap_path), Path(cache_dir))


def reviewed_labels(workspace: Workspace, labels: LabelResult) -> pd.DataFrame:
    """The recording's labels with the label store's reviewed decisions first, the automatic ones
    for the rest (a query of one recording's rows: read fresh each run, so a decision made on
    Review shows at once)."""
    from intent_core.store import overlay_decisions

    if not workspace.store_path.is_file():
        return labels.labels
    try:
        stored = LabelStore(workspace.store_path, labels.recording.dataset).labels(labels.recording.recording_id)
    except (IntentError, sqlite3.Error) as error:
        # A store that cannot be read costs the reviewed labels, not the page.
        st.warning(f"The label store cannot be read ({state.escape_markdown(error)}); showing the automatic labels.")
        return labels.labels
    return overlay_decisions(labels.labels, stored)[0] if len(stored) else labels.labels


def labels_cached(source: RecordingSource, recording: Recording, roadmap_path: Path, workspace: Workspace) -> LabelResult:
    """The automatic labels of a recording with a roadmap, cached while both stay unchanged: in
    the server's memory, and in the workspace's cache for the next server (#31)."""
    key = (source.dataset, str(source.folder), source.key, _fingerprint(source))
    return _labels(recording, source, key, str(roadmap_path), _mtime(roadmap_path), str(workspace.cache_dir))


@st.cache_resource(show_spinner=False, max_entries=8)
def _scene(_recording: Recording, scene_key: tuple, _labels_result: LabelResult | None) -> PlaybackScene:
    if _labels_result is None:
        return PlaybackScene(_recording)
    excluded = _labels_result.labels.set_index("trackId")["excluded"]
    return PlaybackScene(_recording, roads=_labels_result.roads.road, excluded=excluded)


def _labels_key(source: RecordingSource, labels: LabelResult | None, roadmap_path: Path | None) -> tuple[object, ...]:
    """What a recording's labels are made of, for the caches built on them: the recording's files
    and the roadmap's (an object's ``id`` would outlive it: a new object may take it)."""
    return (
        source.dataset,
        str(source.folder),
        source.key,
        _fingerprint(source),
        labels is not None,
        str(roadmap_path),
        _mtime(roadmap_path),
    )


@st.cache_resource(show_spinner=False, max_entries=8)
def _map_background(_recording: Recording, background_key: tuple, cache_dir: str) -> MapBackground:
    return map_background(_recording, Path(cache_dir))


def map_background_cached(recording: Recording, workspace: Workspace) -> MapBackground:
    """The recording's background for the browser and the map's extent: in the server's memory
    while the image file and the recording's meta stay unchanged, and in the workspace's cache
    for the next server (:func:`ui.figures.map_background`)."""
    path = recording.background_path
    try:
        stat = path.stat() if path is not None else None
    except OSError:
        stat = None
    if path is None or stat is None:
        return map_background(recording, None)  # the tracks' bounds: nothing to decode
    key = (str(path), stat.st_size, stat.st_mtime_ns, recording.meta.background_m_per_px, tuple(recording.meta.background_origin_m))
    return _map_background(recording, key, str(workspace.cache_dir))


def scene_cached(source: RecordingSource, recording: Recording, labels: LabelResult | None, roadmap_path: Path | None) -> PlaybackScene:
    """The playback arrays of ``source``'s recording (with its road labels when given), cached."""
    return _scene(recording, _labels_key(source, labels, roadmap_path), labels)


class _FromThread(logging.Filter):
    """Drops the records one thread makes (Streamlit's "missing ScriptRunContext" for a cached
    loader's spinner, which has no page to show in)."""

    def __init__(self, thread: threading.Thread) -> None:
        super().__init__()
        self.thread = thread

    def filter(self, record: logging.LogRecord) -> bool:
        return record.thread != self.thread.ident


def warm_first_recording(argv: list[str]) -> str | None:
    """Read what a page opened without choices shows into the caches the pages use: the data
    folder's recording list, its first recording (the sidebar's default), that recording's labels
    with its location's roadmap, its playback arrays and its background.

    The server runs this once on a thread of its own as it starts, while the browser loads
    Streamlit's page shell, so the first page's run finds them in memory: on the sample with the
    workspace's cache that run took 90-120 ms instead of 150-300 ms, and on 2 cores its reads no
    longer compete with the browser's rendering of the page. A page that asks while this still
    reads waits for the same read (a cached loader computes each value once). Returns None, or why
    nothing (or not everything) was read: the page that shows it says so to the user."""
    quiet = _FromThread(threading.current_thread())
    context_logger = logging.getLogger("streamlit.runtime.scriptrunner_utils.script_run_context")
    context_logger.addFilter(quiet)
    try:
        data_dir = data_dir_from_argv(argv)
        recordings, _ = recording_list(str(data_dir), None)
        if recordings.empty:
            return f"no readable recording in {data_dir}"
        # The sidebar's context for that recording: its own lookups, so the keys are the page's.
        folder = StudioContext(data_dir=data_dir, workspace=Workspace.resolve(), source=None, annotator="", recordings=recordings)
        source = folder.find_source(str(recordings["key"].iloc[0]))
        ctx, workspace = replace(folder, source=source), folder.workspace
        recording = load_recording_cached(source, workspace)
        roadmap_path = ctx.roadmap_path(recording.location_id)
        labels = labels_cached(source, recording, roadmap_path, workspace) if roadmap_path is not None else None
        scene_cached(source, recording, labels, roadmap_path)
        map_background_cached(recording, workspace)
        return None
    except Exception as error:  # a head start only: the page reads again and says what is wrong
        return str(error) or type(error).__name__
    finally:
        context_logger.removeFilter(quiet)


def _load_model(folder: str) -> IntentModel:
    from intent_core.model.checkpoint import IntentModel
    from intent_core.threads import APP_TORCH_THREADS, configure_torch

    configure_torch(threads=APP_TORCH_THREADS)
    return IntentModel.load(folder)


# One loader thread for the whole server: a model (torch's imports, then the weights) loads beside
# the page that asked for it, so Playback draws the map and its agents first (#31), and every
# session asking for the same weights shares the one load.
_MODEL_LOADER: Final[ThreadPoolExecutor] = ThreadPoolExecutor(max_workers=1, thread_name_prefix="model-load")
_model_loads: dict[tuple[str, float], Future[IntentModel]] = {}
_model_loads_lock = threading.Lock()


def _model_key(folder: Path) -> tuple[str, float]:
    return str(folder), _mtime(Path(folder) / MODEL_WEIGHTS_FILE)


def model_load_begun(folder: Path) -> Future[IntentModel] | None:
    """The load of ``folder``'s model (this weights version) if one has started, else None: a page
    can draw first and start it after."""
    with _model_loads_lock:
        return _model_loads.get(_model_key(folder))


def model_loading(folder: Path) -> Future[IntentModel]:
    """The load of a saved model, started the first time it is asked for (per weights version) and
    kept for the server's life; ``result()`` gives the model or raises its one-sentence error."""
    key = _model_key(folder)
    with _model_loads_lock:
        if key not in _model_loads:
            while len(_model_loads) >= MODELS_KEPT:
                del _model_loads[next(iter(_model_loads))]  # the oldest: a page asking again loads it again
            _model_loads[key] = _MODEL_LOADER.submit(_load_model, key[0])
        return _model_loads[key]


def load_model_cached(folder: Path) -> IntentModel:
    """A saved model, cached while its weights stay unchanged; waits for its load."""
    loading = model_loading(folder)
    if loading.done():
        return loading.result()
    with st.spinner("Loading model…"):
        return loading.result()


def rerun_when_loaded(folder: Path) -> None:
    """Rerun the page once ``folder``'s model is loaded: a small fragment looks every MODEL_POLL_S.
    Call it once the load has begun (Playback begins it once the browser has drawn the map, and
    polls from then on)."""

    @st.fragment(run_every=MODEL_POLL_S)
    def model_wait() -> None:
        loading = model_load_begun(folder)
        if loading is not None and loading.done():
            st.rerun()

    model_wait()


@st.cache_resource(show_spinner=False, max_entries=4)
def _predictor(
    _model_object: IntentModel, _recording: Recording, key: tuple, _excluded: pd.Series | None, roadmap_path: str | None
) -> RecordingPredictor:
    from intent_core.model.inference import RecordingPredictor

    roadmap = Roadmap.load(roadmap_path) if roadmap_path else None
    return RecordingPredictor(_model_object, _recording, _excluded, roadmap)


def _predictions_key(model_dir: Path, source: RecordingSource, labels: LabelResult | None, roadmap_path: Path | None) -> tuple[object, ...]:
    return (str(model_dir), _mtime(Path(model_dir) / MODEL_WEIGHTS_FILE), *_labels_key(source, labels, roadmap_path))


def predictor_cached(
    model: IntentModel,
    model_dir: Path,
    source: RecordingSource,
    recording: Recording,
    labels: LabelResult | None,
    roadmap_path: Path | None = None,
) -> RecordingPredictor:
    """A model's batched predictor over ``source``'s recording, cached per model version,
    recording and roadmap (which hides the vehicles past their exit, and feeds junction-relative
    models)."""
    excluded = labels.labels.set_index("trackId")["excluded"] if labels is not None else None
    key = _predictions_key(model_dir, source, labels, roadmap_path)
    return _predictor(model, recording, key, excluded, str(roadmap_path) if roadmap_path is not None else None)


@st.cache_resource(show_spinner=False, max_entries=4)
def _frame_predictions(_predictor: RecordingPredictor, key: tuple, num_frames: int) -> FramePredictions:
    from intent_core.model.inference import FramePredictions

    return FramePredictions(_predictor, num_frames)


def frame_predictions(
    predictor: RecordingPredictor, model_dir: Path, source: RecordingSource, labels: LabelResult | None, roadmap_path: Path | None
) -> FramePredictions:
    """The per-frame predictions of one model on one recording (the predictor
    :func:`predictor_cached` gave for the same arguments), shared by every session (a refreshed
    tab, a second tab) and computed as the player asks for them."""
    key = _predictions_key(model_dir, source, labels, roadmap_path)
    return _frame_predictions(predictor, key, predictor.source_recording.num_frames)


def watch_models(workspace: Workspace, shown: list[Path]) -> None:
    """Rerun the page as soon as the workspace's models differ from the ``shown`` list (a training
    job finished, or a model folder was removed), so every model list is current without a reload."""
    signature = tuple(str(path) for path in shown)

    @st.fragment(run_every=MODEL_WATCH_S)
    def model_watcher() -> None:
        if tuple(str(path) for path in workspace.model_dirs()) != signature:
            st.rerun()

    model_watcher()
