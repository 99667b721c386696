"""Labels between the recordings, the label store and CSV files (export, import, sync).

The automatic labels are synced into the store before anything is exported or reviewed:
:func:`sync_automatic_labels` takes them in and keeps every human decision (a decision whose
automatic label changed under it is flagged for re-review, never overwritten).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from intent_core.constants import STATUS_AUTO
from intent_core.errors import IntentError
from intent_core.fileio import atomic_write_text

if TYPE_CHECKING:
    from intent_core.labelling.pipeline import LabelResult
    from intent_core.store import ImportReport, LabelStore
    from intent_core.workspace import Workspace


def roadmap_path_for(
    location_id: int, data_dir: Path | str, workspace: Workspace, dataset: str | None, roadmap: Path | None = None
) -> Path:
    """The roadmap a location is labelled with: ``roadmap`` when given, else the workspace's edited
    one, else the data folder's; an IntentError saying where to put one when there is none."""
    from intent_core.roadmap import find_roadmap_path, roadmap_filename

    if roadmap is not None:
        return Path(roadmap)
    found = find_roadmap_path(location_id, data_dir, workspace, dataset)
    if found is None:
        raise IntentError(
            f"No roadmap for location {location_id}: pass --roadmap FILE or put {roadmap_filename(location_id)} in {data_dir} "
            "(the Roads page draws one)."
        )
    return found


def sync_automatic_labels(store: LabelStore, labels: pd.DataFrame) -> int:
    """Take one recording's automatic labels into ``store``, every human decision kept; the number
    of decided tracks whose automatic label changed under them (flagged for re-review)."""
    return int(store.import_auto(labels)["flagged"])


def label_into_store(
    store: LabelStore,
    data_dir: Path | str,
    recording_ids: list[int],
    *,
    workspace: Workspace,
    dataset: str | None = None,
    roadmap: Path | None = None,
) -> dict[int, LabelResult]:
    """Label recordings ``recording_ids`` of ``data_dir`` and sync their automatic labels into
    ``store``; the label results by recording id."""
    from intent_core.data import load_recording
    from intent_core.labelling import label_recording
    from intent_core.roadmap import Roadmap

    results = {}
    for recording_id in recording_ids:
        recording = load_recording(data_dir, recording_id, workspace=workspace, dataset=dataset)
        path = roadmap_path_for(recording.location_id, data_dir, workspace, recording.dataset, roadmap)
        result = label_recording(recording, Roadmap.load(path))
        sync_automatic_labels(store, result.labels)
        results[recording_id] = result
    return results


def write_frames_export(result: LabelResult, labels: pd.DataFrame, path: Path) -> Path:
    """The per-frame CSV of one labelled recording with ``labels`` (the store's labels of it: the
    corrected ones)."""
    from intent_core.labelling import write_frames_csv
    from intent_core.labelling.pipeline import frames_table

    write_frames_csv(frames_table(result.recording, result.roads, labels), path)
    return path


@dataclass(frozen=True)
class ExportReport:
    """What :func:`export_labels` wrote."""

    labels: pd.DataFrame
    """The exported rows (the labels CSV's)."""
    recording_ids: list[int]
    decisions: int | None = None
    """Review-round decisions written to the per-decision CSV, or None when none was asked for."""

    @property
    def decided(self) -> int:
        """Tracks with a human decision."""
        return int((self.labels["status"] != STATUS_AUTO).sum())


def export_labels(
    store: LabelStore,
    data_dir: Path | str,
    recording: int | str | None,
    out: Path,
    *,
    workspace: Workspace,
    dataset: str | None = None,
    roadmap: Path | None = None,
    frames_out: Path | None = None,
    decisions_out: Path | None = None,
) -> ExportReport:
    """Sync the automatic labels of one recording (``recording``, an id or key) or of every one
    (``None``) into the store, then write the store's labels CSV to ``out``, and on request one
    recording's per-frame CSV and the review rounds' per-decision CSV."""
    from intent_core.data import find_recording, find_recordings
    from intent_core.labelling import write_labels_csv

    if recording is None:
        ids = [source.recording_id for source in find_recordings(data_dir, dataset)]
    else:
        ids = [find_recording(data_dir, recording, dataset).recording_id]
    if frames_out is not None and len(ids) != 1:
        raise IntentError("--frames-out writes one recording's frames: use it with --recording, not --all.")
    results = label_into_store(store, data_dir, ids, workspace=workspace, dataset=dataset, roadmap=roadmap)
    labels = store.labels() if recording is None else store.labels(ids[0])
    labels = labels[labels["recordingId"].isin(ids)]
    write_labels_csv(labels, out)
    if frames_out is not None:
        write_frames_export(results[ids[0]], labels, frames_out)
    decisions = None
    if decisions_out is not None:
        from intent_core.rounds import ReviewRounds, decisions_csv_text

        table = ReviewRounds(store).decisions_csv_table(recording_ids=ids)
        atomic_write_text(decisions_out, decisions_csv_text(table))
        decisions = len(table)
    return ExportReport(labels=labels, recording_ids=ids, decisions=decisions)


@dataclass(frozen=True)
class ImportRequest:
    """A labels CSV to take into the store, and how."""

    labels_path: Path
    data_dir: Path | None = None
    """Check the labels against these recordings (every recording named there, every track in it);
    without it, against the tracks the store knows."""
    dataset: str | None = None
    overwrite: bool = False
    dry_run: bool = False
    annotator: str | None = None


def import_labels(store: LabelStore, request: ImportRequest, workspace: Workspace) -> ImportReport:
    """Check a labels CSV against the recordings (or the store) and take it into ``store``; the
    store's report of what changed (nothing written on a dry run). Labels naming a recording or a
    track that is not there are refused in one sentence, before anything is written."""
    from intent_core.data import find_recordings, load_recording
    from intent_core.labelling import read_labels_csv
    from intent_core.labelling.labels_csv import check_labels_against_tracks, check_labels_identity

    labels = read_labels_csv(request.labels_path)
    if request.data_dir is not None:
        data_dir = request.data_dir
        sources = find_recordings(data_dir, request.dataset)
        available = {source.recording_id for source in sources}
        check_labels_identity(labels, request.labels_path, {s.recording_id: (s.dataset, s.key) for s in sources}, str(data_dir))
        unknown = sorted(set(labels["recordingId"]) - available)
        if unknown:
            line = int(labels.index[labels["recordingId"] == unknown[0]][0]) + 2
            raise IntentError(f"{request.labels_path.name}, line {line}: recording {unknown[0]:02d} is not in {data_dir}.")
        metas = [
            load_recording(data_dir, int(r), workspace=workspace, dataset=request.dataset).tracks_meta.assign(recordingId=int(r))
            for r in labels["recordingId"].unique()
        ]
        known = pd.concat(metas, ignore_index=True)[["recordingId", "trackId", "initialFrame", "finalFrame"]] if metas else None
        where = str(data_dir)
    else:
        rows = [(r, t) for r, tracks in store.track_ids().items() for t in tracks]
        known = pd.DataFrame(rows, columns=["recordingId", "trackId"]).assign(initialFrame=pd.NA, finalFrame=pd.NA)
        where = f"the label store {store.path}"
    if known is not None:
        check_labels_against_tracks(labels, request.labels_path, known, where)
    return store.import_csv(labels, overwrite=request.overwrite, dry_run=request.dry_run, annotator=request.annotator)
