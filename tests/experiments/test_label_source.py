"""Reviewed labels are the labels (#29): training and evaluation read the label store's decisions
first, automatic labels for the rest, and the provenance says so."""

from __future__ import annotations

from pathlib import Path

import pytest

from intent_core.cli import main
from intent_core.errors import IntentError
from intent_core.experiments import DataSpec
from intent_core.experiments.runs import AUTOMATIC_LABELS, LABELS_AUTO
from intent_core.store import LabelStore, reviewed_decision_counts
from intent_core.workspace import Workspace


def _corrected_store(workspace: Workspace, data_dir: Path) -> tuple[int, str, str]:
    """A store with the automatic labels of recording 7 and one correction; (track, automatic, corrected)."""
    labels = DataSpec(data_dir, workspace=workspace, label_source=LABELS_AUTO).labelled([7])[0][1]
    store = LabelStore(workspace.store_path)
    store.import_auto(labels)
    row = labels[(labels["excluded"] == "") & (labels["maneuver"].isin(["straight", "left", "right"]))].iloc[0]
    corrected = "left" if row["maneuver"] != "left" else "right"
    track = int(row["trackId"])
    store.decide(7, track, expected_version=store.get(7, track).version, annotator="ana", maneuver=corrected)
    return track, str(row["maneuver"]), corrected


def test_the_store_s_decisions_come_first_and_the_provenance_counts_them(small_dataset_dir: Path, tmp_path: Path) -> None:
    workspace = Workspace(tmp_path / "ws")
    track, automatic, corrected = _corrected_store(workspace, small_dataset_dir)
    assert reviewed_decision_counts(workspace.store_path) == {7: 1}

    spec = DataSpec(small_dataset_dir, workspace=workspace)  # the default: the store
    (_, labels), (_, other) = spec.labelled([7, 8])
    row = labels.set_index("trackId").loc[track]
    assert row["maneuver"] == corrected and row["status"] == "corrected" and row["annotator"] == "ana"
    assert (labels.drop(index=labels.index[labels["trackId"] == track])["status"] == "auto").all()
    assert (other["status"] == "auto").all(), "recording 8 has no decision: its automatic labels"
    record = spec.label_source_record()
    assert record == {
        "store": str(workspace.store_path), "decisions": 1, "by_recording": {"7": 1},
        "double_checked": {"tracks": 0, "rounds": {}}, "rest": AUTOMATIC_LABELS,
    }  # fmt: skip

    automatic_only = DataSpec(small_dataset_dir, workspace=workspace, label_source=LABELS_AUTO)
    assert automatic_only.labelled([7])[0][1].set_index("trackId").loc[track, "maneuver"] == automatic
    assert automatic_only.label_source_record() == AUTOMATIC_LABELS
    with pytest.raises(IntentError, match=r"^Unknown label source 'reviewed' \(expected one of store, auto, or labels CSV files\)\.$"):
        DataSpec(small_dataset_dir, workspace=workspace, label_source="reviewed")


def test_without_a_store_nothing_is_created_and_the_labels_are_automatic(small_dataset_dir: Path, tmp_path: Path) -> None:
    workspace = Workspace(tmp_path / "ws")
    spec = DataSpec(small_dataset_dir, workspace=workspace)
    spec.labelled([7])
    assert spec.label_source_record() == AUTOMATIC_LABELS and not workspace.store_path.exists()
    assert reviewed_decision_counts(workspace.store_path) == {}


def test_labels_store_or_auto_stands_alone_on_the_command_line(small_dataset_dir: Path, tmp_path: Path, capsys) -> None:
    status = main(
        ["evaluate", "--model", "data/models/intent-base", "--data", str(small_dataset_dir), "--test", "8", "--labels", "auto",
         "--labels", "x.csv", "--no-write"]
    )  # fmt: skip
    assert status == 1
    assert capsys.readouterr().err.strip() == (
        "error: --labels auto stands alone: give it once, or give labels CSV files instead (got auto x.csv)."
    )


def test_the_provenance_counts_the_tracks_two_annotators_decided_and_the_round_s_kappa(small_dataset_dir: Path, tmp_path: Path) -> None:
    from sklearn.metrics import cohen_kappa_score

    from intent_core.rounds import ReviewRounds, round_candidates

    workspace = Workspace(tmp_path / "ws")
    _corrected_store(workspace, small_dataset_dir)
    store = LabelStore(workspace.store_path)
    rounds = ReviewRounds(store)
    rounds.create("twice", round_candidates(store, {7: 25.0}), annotators=["ana", "bo"], double_share=1.0, created_by="ana", max_tracks=6)
    tracks = rounds.tracks("twice")
    ana, bo = [], []
    for index, (recording_id, track_id) in enumerate(zip(tracks["recording_id"], tracks["track_id"], strict=True)):
        for person, maneuver in (("ana", "left"), ("bo", "left" if index < 4 else "right")):
            rounds.decide("twice", int(recording_id), int(track_id), person, maneuver=maneuver)
        ana.append("left")
        bo.append("left" if index < 4 else "right")
    spec = DataSpec(small_dataset_dir, workspace=workspace)
    spec.labelled([7])
    checked = spec.label_source_record()["double_checked"]
    assert checked["tracks"] == 6
    # ana said left throughout: kappa is 0 however often bo agrees (scikit-learn says the same).
    assert checked["rounds"]["twice"] == pytest.approx(cohen_kappa_score(ana, bo)) == pytest.approx(0.0)
