"""The label store: decisions, audit, optimistic locking, re-import, undo, CSV round trip."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from intent_core.data import load_recording
from intent_core.labelling import label_recording, read_labels_csv, write_labels_csv
from intent_core.roadmap import Roadmap, roadmap_filename
from intent_core.store import LabelStore, StaleEditError


@pytest.fixture(scope="module")
def auto_labels(small_dataset_dir: Path) -> pd.DataFrame:
    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    return label_recording(recording, Roadmap.load(small_dataset_dir / roadmap_filename(101))).labels


def _vehicle(labels: pd.DataFrame, index: int = 0) -> int:
    return int(labels.loc[(labels["excluded"] == "") & (labels["maneuver"] != "unknown"), "trackId"].iloc[index])


def test_import_then_decide_with_audit(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    store = LabelStore(tmp_path / "labels.sqlite")
    assert store.import_auto(auto_labels)["inserted"] == len(auto_labels)
    pd.testing.assert_frame_equal(store.labels(7), auto_labels, check_dtype=False)
    track = _vehicle(auto_labels)
    before = store.get(7, track)
    after = store.decide(7, track, expected_version=before.version, annotator="ana", maneuver="u_turn", note="odd")
    assert after.values["status"] == "corrected" and after.version == before.version + 1
    row = store.labels(7).set_index("trackId").loc[track]
    assert row["maneuver"] == "u_turn" and row["autoManeuver"] == before.values["auto_maneuver"]
    assert row["annotator"] == "ana" and row["updatedAt"].endswith("+00:00")
    audit = store.audit(7, track)
    assert audit[["annotator", "field", "new"]].values.tolist() == [
        ["ana", "maneuver", "u_turn"],
        ["ana", "status", "corrected"],
        ["ana", "note", "odd"],
    ]
    assert store.progress(7).loc[7, "reviewed"] == 1


def test_two_sessions_never_lose_an_update_silently(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    first, second = LabelStore(tmp_path / "labels.sqlite"), LabelStore(tmp_path / "labels.sqlite")
    first.import_auto(auto_labels)
    track = _vehicle(auto_labels)
    seen_by_both = first.get(7, track).version
    first.decide(7, track, expected_version=seen_by_both, annotator="ana", status="accepted")
    with pytest.raises(StaleEditError, match=f"Track {track} of recording 07 was changed by ana at .* \\(now accepted"):
        second.decide(7, track, expected_version=seen_by_both, annotator="bo", maneuver="left")
    assert second.get(7, track).values["status"] == "accepted"
    assert (second.audit(7, track)["annotator"] == "ana").all()


def test_reimport_keeps_human_decisions_and_flags_changed_ones(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(auto_labels)
    decided, untouched = _vehicle(auto_labels, 0), _vehicle(auto_labels, 1)
    store.decide(7, decided, expected_version=store.get(7, decided).version, annotator="ana", maneuver="right")
    changed = auto_labels.copy()
    for track in (decided, untouched):
        changed.loc[changed["trackId"] == track, ["maneuver", "autoManeuver"]] = "u_turn"
    counts = store.import_auto(changed)
    assert counts == {"inserted": 0, "updated": 2, "flagged": 1}
    rows = store.table(7).set_index("track_id")
    assert rows.loc[decided, "maneuver"] == "right" and rows.loc[decided, "status"] == "corrected"
    assert rows.loc[decided, "auto_maneuver"] == "u_turn" and rows.loc[decided, "needs_review"] == 1
    assert rows.loc[untouched, "maneuver"] == "u_turn" and rows.loc[untouched, "needs_review"] == 0
    assert store.import_auto(changed) == {"inserted": 0, "updated": 0, "flagged": 0}, "an unchanged re-import changes nothing"


def test_undo_reverts_the_last_decision(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(auto_labels)
    first, second = _vehicle(auto_labels, 0), _vehicle(auto_labels, 1)
    original = store.get(7, second).values["maneuver"]
    store.decide(7, first, expected_version=store.get(7, first).version, annotator="ana", status="accepted")
    store.decide(7, second, expected_version=store.get(7, second).version, annotator="ana", maneuver="u_turn")
    assert store.undo_last("ana").track_id == second
    assert store.get(7, second).values["maneuver"] == original and store.get(7, second).values["status"] == "auto"
    assert store.undo_last("ana").track_id == first
    assert store.get(7, first).values["status"] == "auto"
    assert store.undo_last("ana") is None
    assert store.undo_last("nobody") is None


def test_export_import_round_trip(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    store = LabelStore(tmp_path / "a.sqlite")
    store.import_auto(auto_labels)
    track = _vehicle(auto_labels)
    store.decide(
        7, track, expected_version=store.get(7, track).version, annotator="ana", maneuver="left", event_frame=123, note='a, "quoted" note'
    )
    path = tmp_path / "labels.csv"
    write_labels_csv(store.labels(), path)
    copy = LabelStore(tmp_path / "b.sqlite")
    copy.import_csv(read_labels_csv(path))
    pd.testing.assert_frame_equal(copy.labels(), store.labels())
    assert copy.labels().set_index("trackId").loc[track, "eventFrame"] == 123


def test_bad_decisions_and_a_corrupt_store_give_one_sentence(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    from intent_core.errors import IntentError

    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(auto_labels)
    track = _vehicle(auto_labels)
    with pytest.raises(IntentError, match="annotator name"):
        store.decide(7, track, expected_version=0, annotator=" ", status="accepted")
    with pytest.raises(ValueError, match="maneuver must be one of"):
        store.decide(7, track, expected_version=0, annotator="ana", maneuver="sideways")
    broken = tmp_path / "broken.sqlite"
    broken.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(IntentError, match="not a readable SQLite database"):
        LabelStore(broken)
