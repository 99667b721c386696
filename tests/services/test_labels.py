"""The labels service: sync into the store, export and import, as the CLI and the pages call it."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from intent_core.data import load_recording
from intent_core.errors import IntentError
from intent_core.labelling import label_recording, read_labels_csv
from intent_core.roadmap import Roadmap, roadmap_filename
from intent_core.services.labels import ImportRequest, export_labels, import_labels, label_into_store, roadmap_path_for
from intent_core.store import LabelStore
from intent_core.workspace import Workspace


def test_export_writes_the_automatic_labels_with_the_human_decisions_over_them(small_dataset_dir: Path, tmp_path: Path) -> None:
    workspace, store = Workspace(tmp_path / "ws"), LabelStore(tmp_path / "labels.sqlite")
    auto = label_recording(load_recording(small_dataset_dir, 7), Roadmap.load(small_dataset_dir / roadmap_filename(101))).labels
    kept = auto[auto["maneuver"].isin(["straight", "left"])].iloc[0]
    label_into_store(store, small_dataset_dir, [7], workspace=workspace)
    version = int(store.table(7).set_index("track_id").loc[int(kept["trackId"]), "version"])
    corrected = "right" if kept["maneuver"] != "right" else "left"
    store.decide(7, int(kept["trackId"]), expected_version=version, annotator="ana", status="corrected", maneuver=corrected)

    report = export_labels(store, small_dataset_dir, "07", tmp_path / "labels.csv", workspace=workspace, frames_out=tmp_path / "frames.csv")
    written = read_labels_csv(tmp_path / "labels.csv").set_index("trackId")
    assert report.recording_ids == [7] and report.decided == 1 and len(written) == len(auto)
    assert written.loc[int(kept["trackId"]), "maneuver"] == corrected and written.loc[int(kept["trackId"]), "status"] == "corrected"
    others = auto.set_index("trackId").drop(index=int(kept["trackId"]))
    assert (written.loc[others.index, "maneuver"] == others["maneuver"]).all(), "every other track keeps its automatic label"
    frames = pd.read_csv(tmp_path / "frames.csv")
    assert set(frames.loc[frames["trackId"] == int(kept["trackId"]), "maneuver"]) == {corrected}, "the per-frame CSV has the correction"
    with pytest.raises(IntentError, match="--frames-out writes one recording's frames"):
        export_labels(store, small_dataset_dir, None, tmp_path / "all.csv", workspace=workspace, frames_out=tmp_path / "f.csv")
    everything = export_labels(store, small_dataset_dir, None, tmp_path / "all.csv", workspace=workspace)
    assert everything.recording_ids == [7, 8] and set(read_labels_csv(tmp_path / "all.csv")["recordingId"]) == {7, 8}


def test_a_location_without_a_roadmap_says_where_to_put_one(small_dataset_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(IntentError, match=r"^No roadmap for location 999: pass --roadmap FILE or put location_999\.roadmap\.json in "):
        roadmap_path_for(999, small_dataset_dir, Workspace(tmp_path / "ws"), "ind")
    assert roadmap_path_for(101, small_dataset_dir, Workspace(tmp_path / "ws"), "ind") == small_dataset_dir / roadmap_filename(101)


def test_import_refuses_a_recording_the_folder_lacks_and_a_dry_run_writes_nothing(small_dataset_dir: Path, tmp_path: Path) -> None:
    workspace, store = Workspace(tmp_path / "ws"), LabelStore(tmp_path / "labels.sqlite")
    export_labels(store, small_dataset_dir, "07", tmp_path / "labels.csv", workspace=workspace)
    edited = read_labels_csv(tmp_path / "labels.csv")
    track = int(edited.loc[edited["maneuver"] == "straight", "trackId"].iloc[0])
    edited.loc[edited["trackId"] == track, ["maneuver", "status", "annotator", "updatedAt"]] = [
        "left", "corrected", "bo", "2026-01-05T09:30:00+00:00",
    ]  # fmt: skip
    edited.to_csv(tmp_path / "edited.csv", index=False)
    before = store.labels(7)
    report = import_labels(store, ImportRequest(tmp_path / "edited.csv", small_dataset_dir, dry_run=True), workspace)
    assert any(change["trackId"] == track and change["new"] == "left" for change in report.changes)
    pd.testing.assert_frame_equal(store.labels(7), before)
    import_labels(store, ImportRequest(tmp_path / "edited.csv", small_dataset_dir, annotator="bo"), workspace)
    assert store.labels(7).set_index("trackId").loc[track, "maneuver"] == "left"

    elsewhere = edited.assign(recordingId=9)
    elsewhere.drop(columns=["dataset", "recordingName"], errors="ignore").to_csv(tmp_path / "other.csv", index=False)
    with pytest.raises(IntentError, match=r"^other\.csv, line 2: recording 09 is not in "):
        import_labels(store, ImportRequest(tmp_path / "other.csv", small_dataset_dir), workspace)
