"""The label store: decisions, audit, optimistic locking, re-import, undo, CSV round trip."""

from __future__ import annotations

import shutil
import sqlite3
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pandas as pd
import pytest

from intent_core.data import load_recording
from intent_core.errors import IntentError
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
    # The pipeline's own changes are audited under its name: the new automatic maneuver of each.
    before = auto_labels.set_index("trackId")["autoManeuver"]
    pipeline = store.audit(7).query("annotator == 'pipeline'")
    assert pipeline[["track_id", "field", "old", "new"]].values.tolist() == [
        [decided, "auto_maneuver", before[decided], "u_turn"],
        [untouched, "auto_maneuver", before[untouched], "u_turn"],
    ]
    # Confirming the flagged track's decision as it stands clears the flag, and the audit says so (1 -> 0).
    store.decide(7, decided, expected_version=store.get(7, decided).version, annotator="bo", maneuver="right")
    assert store.table(7).set_index("track_id").loc[decided, "needs_review"] == 0
    flag_rows = store.audit(7, decided).query("field == 'needs_review'")
    assert flag_rows[["annotator", "old", "new"]].astype(str).values.tolist() == [["bo", "1", "0"]]
    # The audit of the whole store (no filter) holds every recording's rows.
    everything = store.audit()
    assert len(everything) == 5
    pd.testing.assert_frame_equal(everything, store.audit(7))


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


def test_an_undo_that_fails_half_way_changes_nothing(auto_labels: pd.DataFrame, tmp_path: Path, monkeypatch) -> None:
    """The revert and the row that marks the decision undone are one transaction: were the revert
    kept alone, the next undo would take back the revert itself."""
    import intent_core.store as store_module

    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(auto_labels)
    track = _vehicle(auto_labels, 0)
    store.decide(7, track, expected_version=store.get(7, track).version, annotator="ana", maneuver="u_turn")
    decided, audit_rows = store.get(7, track), len(store.audit(7, track))
    written = store_module.write_audit

    def audit_but_not_the_undo(connection, decision, key, at, annotator, field, old, new, *, dataset) -> None:
        if field == "undo":
            raise sqlite3.OperationalError("disk I/O error")
        written(connection, decision, key, at, annotator, field, old, new, dataset=dataset)

    monkeypatch.setattr(store_module, "write_audit", audit_but_not_the_undo)
    with pytest.raises(IntentError):
        store.undo_last("ana")
    assert store.get(7, track).values == decided.values
    assert len(store.audit(7, track)) == audit_rows
    monkeypatch.setattr(store_module, "write_audit", written)
    assert store.undo_last("ana").values["status"] == "auto"
    assert store.undo_last("ana") is None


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
    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(auto_labels)
    track = _vehicle(auto_labels)
    with pytest.raises(IntentError, match="annotator name"):
        store.decide(7, track, expected_version=0, annotator=" ", status="accepted")
    with pytest.raises(ValueError, match="maneuver must be one of"):
        store.decide(7, track, expected_version=0, annotator="ana", maneuver="sideways")
    broken = tmp_path / "broken.sqlite"
    broken.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(IntentError, match=r"is damaged \(file is not a database\): nothing was read or written; restore it"):
        LabelStore(broken)


def test_every_store_fault_is_one_sentence_and_loses_nothing(auto_labels: pd.DataFrame, tmp_path: Path, monkeypatch) -> None:
    """#32: truncated or damaged files, a held write lock and a read-only file gave raw sqlite3
    errors; a 0-byte file was taken as a new, empty store."""
    import sqlite3

    import intent_core.store as store_module
    from intent_core.store import LabelStoreError

    path = tmp_path / "labels.sqlite"
    store, track = _decided_store(auto_labels, path)
    decided = store.get(7, track).values

    empty = tmp_path / "empty.sqlite"
    empty.touch()
    with pytest.raises(LabelStoreError, match="is an empty file \\(0 bytes\\), not a new store"):
        LabelStore(empty)
    assert empty.stat().st_size == 0, "nothing written into it"

    truncated = tmp_path / "truncated.sqlite"
    truncated.write_bytes(path.read_bytes()[:100])
    with pytest.raises(LabelStoreError, match=r"damaged|cannot be used"):
        LabelStore(truncated).table()

    # Another process holds the write lock (a long import): a decision waits, then one sentence
    # that names the holder; the decision made before is still there.
    monkeypatch.setattr(store_module, "WAIT_S", 0.2)
    holder = sqlite3.connect(path, isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")
    (tmp_path / "labels.sqlite.holder").write_text("process 4242 (python -m intent_core import)")
    with pytest.raises(
        LabelStoreError, match=r"is busy: its write lock is held by process 4242 \(python -m intent_core import\); nothing was saved"
    ):
        store.decide(7, track, expected_version=store.get(7, track).version, annotator="bo", maneuver="right")
    holder.execute("ROLLBACK")
    holder.close()
    (tmp_path / "labels.sqlite.holder").unlink()
    assert store.get(7, track).values == decided

    # A file that may be read and not written (a read-only mode; as root, chmod alone stops nothing).
    real_connect = sqlite3.connect
    monkeypatch.setattr(store_module.sqlite3, "connect", lambda target, **kw: real_connect(f"file:{target}?mode=ro", uri=True, **kw))
    with pytest.raises(LabelStoreError, match=r"is read-only \(its file, folder or disk\): nothing was saved"):
        store.decide(7, track, expected_version=store.get(7, track).version, annotator="bo", maneuver="right")
    monkeypatch.setattr(store_module.sqlite3, "connect", real_connect)
    assert store.get(7, track).values == decided


def test_a_second_import_queues_behind_the_first(auto_labels: pd.DataFrame, tmp_path: Path, monkeypatch) -> None:
    """#32: a second concurrent import failed after 10 s; it now waits for the first (IMPORT_WAIT_S)."""
    import sqlite3
    import threading

    path = tmp_path / "labels.sqlite"
    store, _ = _decided_store(auto_labels, path)
    exported = store.labels()
    second = LabelStore(path)
    holder = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
    holder.execute("BEGIN IMMEDIATE")
    release = threading.Timer(1.5, lambda: holder.execute("ROLLBACK"))
    release.start()
    import intent_core.store as store_module

    monkeypatch.setattr(store_module, "WAIT_S", 0.2)  # a decision would give up long before
    report = second.import_csv(exported)
    release.join()
    holder.close()
    assert report.unchanged == len(exported)


def test_a_decision_that_changes_nothing_writes_nothing(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(auto_labels)
    track = _vehicle(auto_labels)
    accepted = store.decide(7, track, expected_version=store.get(7, track).version, annotator="ana", status="accepted")
    again = store.decide(7, track, expected_version=accepted.version, annotator="ana", status="accepted")
    assert again.values["decision"] is None and store.get(7, track).version == accepted.version
    assert len(store.audit(7, track)) == 1
    # A note or an event frame alone is a decision like any other, with its audit row.
    noted = store.decide(7, track, expected_version=accepted.version, annotator="bo", note="=1+1")
    framed = store.decide(7, track, expected_version=noted.version, annotator="bo", event_frame=10)
    assert framed.version == accepted.version + 2
    assert store.audit(7, track)[["annotator", "field", "new"]].values.tolist()[1:] == [
        ["bo", "note", "=1+1"], ["bo", "event_frame", "10"], ["bo", "status", "corrected"],
    ]  # fmt: skip


def _decided_store(auto_labels: pd.DataFrame, path: Path) -> tuple[LabelStore, int]:
    store = LabelStore(path)
    store.import_auto(auto_labels)
    track = _vehicle(auto_labels)
    store.decide(7, track, expected_version=store.get(7, track).version, annotator="alice", maneuver="left")
    return store, track


def test_import_of_an_older_export_keeps_newer_human_decisions(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    older = tmp_path / "older.csv"
    fresh = LabelStore(tmp_path / "before.sqlite")
    fresh.import_auto(auto_labels)
    write_labels_csv(fresh.labels(), older)  # exported before alice decided: track still auto
    store, track = _decided_store(auto_labels, tmp_path / "labels.sqlite")
    version = store.get(7, track).version

    dry = store.import_csv(read_labels_csv(older), dry_run=True)
    assert dry.kept_newer == [(7, track)] and dry.written == 0 and store.get(7, track).version == version
    report = store.import_csv(read_labels_csv(older))
    assert report.kept_newer == [(7, track)] and report.written == 0
    assert report.summary().endswith("kept 1 newer decision(s); use --overwrite to replace them")
    kept = store.get(7, track).values
    assert (kept["status"], kept["maneuver"], kept["annotator"]) == ("corrected", "left", "alice")

    replaced = store.import_csv(read_labels_csv(older), overwrite=True, annotator="carol")
    assert replaced.written == 1
    now = store.get(7, track).values
    assert (now["status"], now["annotator"]) == ("auto", "")
    audit = store.audit(7, track)
    assert audit["annotator"].tolist()[-2:] == ["carol", "carol"]
    assert sorted(audit["field"].tolist()[-2:]) == ["maneuver", "status"]
    assert store.import_csv(read_labels_csv(older)).written == 0, "an unchanged import writes nothing"


def test_a_newer_export_replaces_an_older_decision_with_audit(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    source, track = _decided_store(auto_labels, tmp_path / "a.sqlite")
    target = LabelStore(tmp_path / "b.sqlite")
    target.import_auto(auto_labels)
    target.decide(7, track, expected_version=target.get(7, track).version, annotator="bo", maneuver="right")
    # bo decided first; alice's later decision arrives in her export.
    path = tmp_path / "alice.csv"
    labels = source.labels()
    later = (datetime.now(UTC) + timedelta(seconds=60)).isoformat(timespec="seconds")  # within the clocks' tolerance
    labels.loc[labels["trackId"] == track, "updatedAt"] = later
    write_labels_csv(labels, path)
    report = target.import_csv(read_labels_csv(path))
    assert report.written == 1 and not report.kept_newer and not report.future_dated
    assert target.get(7, track).values["maneuver"] == "left"
    last = target.audit(7, track).iloc[-1]
    assert (last["annotator"], last["field"], last["old"], last["new"]) == ("alice", "maneuver", "right", "left")


def test_a_row_dated_in_the_future_is_refused_with_its_line(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    """#32: a row dated 2099 (a laptop's clock ahead) replaced today's correction on a plain import."""
    source, track = _decided_store(auto_labels, tmp_path / "a.sqlite")
    target = LabelStore(tmp_path / "b.sqlite")
    target.import_auto(auto_labels)
    target.decide(7, track, expected_version=target.get(7, track).version, annotator="bo", maneuver="right")
    labels = source.labels()
    labels.loc[labels["trackId"] == track, "updatedAt"] = "2099-01-01T00:00:00+00:00"
    path = tmp_path / "ahead.csv"
    write_labels_csv(labels, path)
    line = int(labels.reset_index(drop=True).index[labels["trackId"].to_numpy() == track][0]) + 2
    report = target.import_csv(read_labels_csv(path))
    assert report.future_dated == [(line, "2099-01-01T00:00:00+00:00")] and report.written == 0
    assert (
        f"refused 1 row(s) dated in the future (line {line}: updatedAt 2099-01-01T00:00:00+00:00, more than 5 min ahead" in report.summary()
    )
    assert target.get(7, track).values["maneuver"] == "right", "today's decision stays"
    taken = target.import_csv(read_labels_csv(path), overwrite=True)
    assert taken.written == 1 and taken.taken_as_now == 1
    stored = datetime.fromisoformat(target.get(7, track).values["updated_at"])
    assert abs((stored - datetime.now(UTC)).total_seconds()) < 60, "kept at the import's own time, not 2099"


@pytest.mark.slow
def test_import_refuses_unknown_tracks_and_frames_and_stays_atomic(
    auto_labels: pd.DataFrame, small_dataset_dir: Path, tmp_path: Path
) -> None:
    import subprocess
    import sys

    store, track = _decided_store(auto_labels, tmp_path / "labels.sqlite")
    before = store.labels()
    good = tmp_path / "good.csv"
    write_labels_csv(before, good)
    lines = good.read_text().splitlines()
    header = lines[0].split(",")

    def cli(csv: Path, *extra: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "intent_core", "import", "--labels", str(csv), "--store", str(store.path), *extra],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip

    def with_cell(line: int, column: str, value: str, **more: str) -> Path:
        edited = [row.split(",") for row in lines]
        for name, text in {column: value, **more}.items():
            edited[line - 1][header.index(name)] = text
        path = tmp_path / f"edited_{column}_{line}.csv"
        path.write_text("\n".join(",".join(row) for row in edited) + "\n")
        return path

    # Change a row early in the file, then break a later one: nothing at all may be written.
    early = with_cell(2, "note", "changed")
    broken = [row.split(",") for row in early.read_text().splitlines()]
    broken[5][header.index("trackId")] = "99999"
    bad_track = tmp_path / "bad_track.csv"
    bad_track.write_text("\n".join(",".join(row) for row in broken) + "\n")
    result = cli(bad_track)
    assert result.returncode == 1 and "line 6" in result.stderr and "track 99999 is not in recording 07" in result.stderr
    pd.testing.assert_frame_equal(store.labels(), before)

    out_of_range = with_cell(4, "eventFrame", "100000")
    result = cli(out_of_range, "--data", str(small_dataset_dir))
    assert result.returncode == 1 and "line 4" in result.stderr and "frame 100000 lies outside track" in result.stderr
    result = cli(with_cell(3, "recordingId", "42"), "--data", str(small_dataset_dir))
    assert result.returncode == 1 and "line 3: recording 42 is not in" in result.stderr
    # Inconsistent rows: a decision without an annotator, a pedestrian that is not excluded.
    decided_line = 2 + int(before.index[before["trackId"] == track][0])
    result = cli(with_cell(decided_line, "annotator", ""))
    assert result.returncode == 1 and f"line {decided_line}" in result.stderr and "an annotator for a human decision" in result.stderr
    pedestrian_line = 2 + int(before.index[before["class"] == "pedestrian"][0])
    result = cli(with_cell(pedestrian_line, "excluded", "", maneuver="straight", autoManeuver="straight"))
    assert result.returncode == 1 and "'pedestrian' for a pedestrian track" in result.stderr
    pd.testing.assert_frame_equal(store.labels(), before)

    dry = cli(early, "--dry-run", "--data", str(small_dataset_dir))
    assert dry.returncode == 0, dry.stderr
    assert "note '' -> 'changed'" in dry.stdout and "would write 1 track(s)" in dry.stdout and "dry run" in dry.stdout
    pd.testing.assert_frame_equal(store.labels(), before)
    done = cli(early, "--annotator", "dana")
    assert done.returncode == 0 and "wrote 1 track(s)" in done.stdout
    assert store.audit(7).iloc[-1][["annotator", "field", "new"]].tolist() == ["dana", "note", "changed"]


def test_annotators_are_everyone_who_decided_most_recent_first(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(auto_labels)
    assert store.annotators() == []
    first, second = _vehicle(auto_labels, 0), _vehicle(auto_labels, 1)
    store.decide(7, first, expected_version=store.get(7, first).version, annotator="ann", status="accepted")
    store.decide(7, second, expected_version=store.get(7, second).version, annotator="bob", status="accepted")
    assert store.annotators() == ["bob", "ann"]
    store.decide(7, first, expected_version=store.get(7, first).version, annotator="ann", maneuver="right", status="corrected")
    assert store.annotators() == ["ann", "bob"]


def test_a_dry_run_import_reports_each_change_and_writes_nothing(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(auto_labels)
    track = _vehicle(auto_labels)
    edited = auto_labels.copy()
    edited.loc[edited["trackId"] == track, ["maneuver", "status", "annotator", "updatedAt"]] = [
        "u_turn", "corrected", "cy", "2026-12-15T10:00:00+00:00",
    ]  # fmt: skip
    before = store.get(7, track)
    report = store.import_csv(edited, dry_run=True)
    assert report.dry_run and report.written == 1 and report.unchanged == len(auto_labels) - 1
    maneuver = next(change for change in report.changes if change["field"] == "maneuver")
    assert maneuver == {"recordingId": 7, "trackId": track, "field": "maneuver", "old": before.values["maneuver"], "new": "u_turn"}
    assert report.summary() == f"would write 1 track(s), {len(auto_labels) - 1} unchanged"
    assert store.get(7, track) == before and store.audit(7, track).empty, "a dry run writes nothing"


def test_a_stale_edit_names_who_changed_the_track_or_someone() -> None:
    named = StaleEditError(7, 3, {"annotator": "ana", "updated_at": "2026-12-15T10:00:00+00:00", "status": "accepted", "maneuver": "left"})
    assert str(named) == (
        "Track 3 of recording 07 was changed by ana at 2026-12-15T10:00:00+00:00 (now accepted, maneuver left): "
        "your change was not saved; review the current value."
    )
    anonymous = StaleEditError(7, 3, {"annotator": "", "status": "auto", "maneuver": ""})
    assert "changed by someone at an unknown time (now auto, maneuver –)" in str(anonymous)


def test_a_decision_without_an_annotator_or_with_an_unknown_status_is_one_sentence(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(auto_labels)
    track = _vehicle(auto_labels)
    version = store.get(7, track).version
    with pytest.raises(ValueError) as bad_status:
        store.decide(7, track, expected_version=version, annotator="ana", status="maybe")
    assert str(bad_status.value) == "status must be one of auto, accepted, corrected, rejected, got 'maybe'"
    with pytest.raises(IntentError) as nameless:
        store.decide(7, track, expected_version=version, annotator="  ", status="accepted")
    assert str(nameless.value) == "Enter your annotator name in the sidebar first: every decision is stored with it."
    assert store.get(7, track).version == version, "nothing was written"


def test_a_maneuver_key_on_the_automatic_maneuver_is_an_accept_and_unknown_clears_the_event(
    auto_labels: pd.DataFrame, tmp_path: Path
) -> None:
    """#29: ``s`` on a track the pipeline calls straight is an accept (with the automatic event
    frame back after a correction), not a correction; ``k`` (unknown) leaves no event frame."""
    from intent_core.store import maneuver_decision

    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(auto_labels)
    track = _vehicle(auto_labels)
    auto = store.get(7, track).values
    other = next(m for m in ("straight", "left", "right") if m != auto["auto_maneuver"])
    corrected = store.decide(7, track, expected_version=store.get(7, track).version, annotator="ana", **maneuver_decision(
        auto["auto_maneuver"], auto["auto_event_frame"], other))  # fmt: skip
    assert corrected.values["status"] == "corrected" and corrected.values["event_frame"] == auto["auto_event_frame"]
    moved = store.decide(7, track, expected_version=corrected.version, annotator="ana", event_frame=int(auto["auto_event_frame"]) + 5)
    back = store.decide(7, track, expected_version=moved.version, annotator="ana", **maneuver_decision(
        auto["auto_maneuver"], auto["auto_event_frame"], auto["auto_maneuver"]))  # fmt: skip
    assert back.values["status"] == "accepted" and back.values["maneuver"] == auto["auto_maneuver"]
    assert back.values["event_frame"] == auto["auto_event_frame"], "the automatic event frame comes back with the accept"
    unknown = store.decide(7, track, expected_version=back.version, annotator="ana", **maneuver_decision(
        auto["auto_maneuver"], auto["auto_event_frame"], "unknown"))  # fmt: skip
    assert unknown.values["status"] == "corrected" and unknown.values["maneuver"] == "unknown" and unknown.values["event_frame"] is None
    row = store.labels(7).set_index("trackId").loc[track]
    assert row["maneuver"] == "unknown" and pd.isna(row["eventFrame"])


def test_overlay_takes_each_human_decision_and_leaves_the_rest_automatic(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    from intent_core.store import overlay_decisions

    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(auto_labels)
    first, second = _vehicle(auto_labels, 0), _vehicle(auto_labels, 1)
    store.decide(7, first, expected_version=store.get(7, first).version, annotator="ana", maneuver="u_turn", event_frame=123, note="n")
    store.decide(7, second, expected_version=store.get(7, second).version, annotator="bo", status="rejected")
    merged, taken = overlay_decisions(auto_labels, store.labels(7))
    assert taken == 2 and len(merged) == len(auto_labels)
    by_track = merged.set_index("trackId")
    assert by_track.loc[first, ["maneuver", "eventFrame", "status", "annotator", "note"]].tolist() == [
        "u_turn",
        123,
        "corrected",
        "ana",
        "n",
    ]
    assert by_track.loc[second, "status"] == "rejected" and by_track.loc[second, "annotator"] == "bo"
    rest = merged[~merged["trackId"].isin([first, second])].reset_index(drop=True)
    expected = auto_labels[~auto_labels["trackId"].isin([first, second])].reset_index(drop=True)
    pd.testing.assert_frame_equal(rest, expected, check_dtype=False)
    assert overlay_decisions(auto_labels, store.labels(7).assign(status="auto"))[1] == 0


def test_two_datasets_sit_side_by_side_and_each_store_refuses_the_others_labels(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    from intent_core.store import LabelStoreError

    path = tmp_path / "labels.sqlite"
    ind = LabelStore(path, "ind")
    ind.import_auto(auto_labels)
    assert set(ind.labels()["recordingName"]) == {"07"} and set(ind.labels()["dataset"]) == {"ind"}
    track = _vehicle(auto_labels)
    ind.decide(7, track, expected_version=ind.get(7, track).version, annotator="ana", maneuver="left")
    before = ind.labels()
    # rounD's recording 07 in the same workspace: the same number, another recording.
    other = auto_labels.assign(dataset="round", autoManeuver="straight", maneuver="straight")
    with pytest.raises(LabelStoreError) as refused:
        ind.import_auto(other)
    assert str(refused.value) == (
        f"recording 07 is '07' of round, but the label store {path} is open for the ind labels: nothing was changed; "
        "open it for round (--dataset round, or --data with its folder)."
    )
    csv_path = tmp_path / "other.csv"
    write_labels_csv(other.assign(status="accepted", annotator="bo", updatedAt="2026-01-01T00:00:00+00:00"), csv_path)
    with pytest.raises(LabelStoreError, match=r"^Line 2 of the labels CSV: recording 07 is '07' of round, but the label store "):
        ind.import_csv(read_labels_csv(csv_path), overwrite=True)
    pd.testing.assert_frame_equal(ind.labels(), before)

    rounds = LabelStore(path, "round")
    assert rounds.labels().empty, "inD's rows are not rounD's"
    rounds.import_csv(read_labels_csv(csv_path))
    rounds.decide(7, track, expected_version=rounds.get(7, track).version, annotator="bo", maneuver="right")
    assert rounds.labels().set_index("trackId").loc[track, "maneuver"] == "right"
    pd.testing.assert_frame_equal(LabelStore(path, "ind").labels(), before)
    assert set(rounds.audit()["annotator"]) == {"bo"} and set(ind.audit()["annotator"]) == {"ana"}
    assert LabelStore(path).datasets() == ["ind", "round"]
    with pytest.raises(LabelStoreError, match=r"holds the labels of 2 datasets \(ind, round\): name the one to use"):
        LabelStore(path).labels()
    # A CSV from before recordings had names (no identity columns) still imports by number.
    old_csv = tmp_path / "old.csv"
    ind.labels().drop(columns=["dataset", "recordingName"]).to_csv(old_csv, index=False)
    assert ind.import_csv(read_labels_csv(old_csv)).written == 0


def test_a_number_the_dataset_holds_for_another_recording_is_refused(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    from intent_core.store import LabelStoreError

    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(auto_labels.assign(dataset="interaction", recordingName="Crossing/000"))
    with pytest.raises(LabelStoreError, match=r"holds recording 07 of interaction as 'Crossing/000': nothing was changed"):
        store.import_auto(auto_labels.assign(dataset="interaction", recordingName="Roundabout/000"))


def test_rows_from_before_names_take_the_name_of_the_recording_next_opened(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(auto_labels.drop(columns=["dataset", "recordingName"]))
    assert set(store.labels()["recordingName"]) == {""}, "nothing named them"
    store.import_auto(auto_labels)
    assert set(zip(store.labels()["dataset"], store.labels()["recordingName"], strict=True)) == {("ind", "07")}


def test_the_overlay_leaves_out_decisions_named_for_another_recording(auto_labels: pd.DataFrame, tmp_path: Path) -> None:
    from intent_core.store import overlay_decisions

    store = LabelStore(tmp_path / "labels.sqlite")
    store.import_auto(auto_labels)
    track = _vehicle(auto_labels)
    store.decide(7, track, expected_version=store.get(7, track).version, annotator="ana", maneuver="left")
    assert overlay_decisions(auto_labels, store.labels(7))[1] == 1
    assert overlay_decisions(auto_labels.assign(dataset="round"), store.labels(7))[1] == 0, "rounD's 07 is another recording"
    unnamed = store.labels(7).assign(dataset="", recordingName="")
    assert overlay_decisions(auto_labels.assign(dataset="round"), unnamed)[1] == 1, "a row from before names is taken by number"


def test_a_store_made_by_the_version_before_datasets_keyed_it_migrates_with_nothing_lost(tmp_path: Path) -> None:
    """tests/fixtures/labels_v2.sqlite was written by the code of a4a3add (see make_store_v2.py)."""
    from intent_core.rounds import ReviewRounds
    from intent_core.store import SCHEMA_VERSION

    path = tmp_path / "labels.sqlite"
    shutil.copy(Path(__file__).parent / "fixtures" / "labels_v2.sqlite", path)

    def rows(table: str) -> list[dict]:
        with sqlite3.connect(path) as connection:
            connection.row_factory = sqlite3.Row
            return [dict(row) for row in connection.execute(f"SELECT * FROM {table} ORDER BY rowid")]

    before = {table: rows(table) for table in ("labels", "audit", "rounds", "round_tracks", "round_decisions")}
    assert len(before["labels"]) == 115 and len(before["audit"]) == 20 and len(before["round_decisions"]) == 9
    store = LabelStore(path, "ind")
    with sqlite3.connect(path) as connection:
        assert connection.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 3
    assert rows("labels") == before["labels"], "every label row, every value, the same"
    assert rows("audit") == [{**row, "dataset": "ind"} for row in before["audit"]]
    assert rows("rounds") == [{**row, "dataset": "ind"} for row in before["rounds"]]
    assert rows("round_tracks") == before["round_tracks"] and rows("round_decisions") == before["round_decisions"]
    decided = store.labels()[store.labels()["status"] != "auto"]
    assert len(decided) == sum(row["status"] != "auto" for row in before["labels"]) >= 2 and "turns late" in set(decided["note"])
    assert ReviewRounds(store).names() == ["pilot"] and ReviewRounds(store).agreement("pilot").tracks == 6
    assert store.undo_last("ana") is not None, "the audit still knows ana's decisions"
