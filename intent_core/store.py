"""The label store: every review decision on disk (SQLite, WAL) the moment it is made.

One row per (dataset, recordingId, trackId) with the pipeline's values (auto*), the current values, status,
annotator, updatedAt, note and a version; an append-only audit table records who changed which
field when, from what to what. Saves use optimistic locking: a save names the version it was
based on and is refused when someone saved the track in between (StaleEditError, with the
current values). Re-importing automatic labels never overwrites a human decision; when the
pipeline's answer changes under a decided track, the track is flagged for re-review.

Datasets sit side by side in one store file: a :class:`LabelStore` is opened for one dataset (its
rows, its audit and its review rounds), and recording 07 of inD is not recording 07 of rounD.
"""

from __future__ import annotations

import contextlib
import os
import sqlite3
import sys
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any, Final

import numpy as np
import pandas as pd

from intent_core.constants import EXCLUDED_NONE, MANEUVER_UNKNOWN, MANEUVERS, STATUS_ACCEPTED, STATUS_AUTO, STATUS_CORRECTED, STATUSES
from intent_core.errors import IntentError
from intent_core.labelling.labels_csv import IDENTITY_COLUMNS, LABEL_COLUMNS

_SCHEMA: Final[str] = """
CREATE TABLE IF NOT EXISTS labels (
    recording_id INTEGER NOT NULL, track_id INTEGER NOT NULL, class TEXT NOT NULL DEFAULT '',
    excluded TEXT NOT NULL DEFAULT '', entry_road TEXT NOT NULL DEFAULT '', exit_road TEXT NOT NULL DEFAULT '',
    maneuver TEXT NOT NULL DEFAULT '', event_frame INTEGER, auto_maneuver TEXT NOT NULL DEFAULT '', auto_event_frame INTEGER,
    status TEXT NOT NULL DEFAULT 'auto', annotator TEXT NOT NULL DEFAULT '', updated_at TEXT NOT NULL DEFAULT '',
    note TEXT NOT NULL DEFAULT '', version INTEGER NOT NULL DEFAULT 0, needs_review INTEGER NOT NULL DEFAULT 0,
    PRIMARY KEY (recording_id, track_id)
);
CREATE TABLE IF NOT EXISTS audit (
    id INTEGER PRIMARY KEY AUTOINCREMENT, decision TEXT NOT NULL, recording_id INTEGER NOT NULL, track_id INTEGER NOT NULL,
    at TEXT NOT NULL, annotator TEXT NOT NULL, field TEXT NOT NULL, old TEXT, new TEXT
);
CREATE INDEX IF NOT EXISTS audit_track ON audit (recording_id, track_id);
"""
# Each step takes a store of the version before it (PRAGMA user_version) to the next one. Only
# additions: a store of any earlier version keeps every row. Version 0 is a store from before
# versions were kept (its tables are _SCHEMA's).
_MIGRATIONS: Final[tuple[str, ...]] = (
    # 1: review rounds (intent_core.rounds): double review, agreement and adjudication.
    """
    CREATE TABLE IF NOT EXISTS rounds (
        name TEXT PRIMARY KEY, created_at TEXT NOT NULL, created_by TEXT NOT NULL, double_share REAL NOT NULL,
        seed INTEGER NOT NULL, tolerance_s REAL NOT NULL, annotators TEXT NOT NULL, adjudicator TEXT NOT NULL DEFAULT ''
    );
    CREATE TABLE IF NOT EXISTS round_tracks (
        round TEXT NOT NULL, recording_id INTEGER NOT NULL, track_id INTEGER NOT NULL, reviewers TEXT NOT NULL,
        frame_rate_hz REAL NOT NULL, PRIMARY KEY (round, recording_id, track_id)
    );
    CREATE TABLE IF NOT EXISTS round_decisions (
        id INTEGER PRIMARY KEY AUTOINCREMENT, round TEXT NOT NULL, recording_id INTEGER NOT NULL, track_id INTEGER NOT NULL,
        annotator TEXT NOT NULL, role TEXT NOT NULL, status TEXT NOT NULL, maneuver TEXT NOT NULL, event_frame INTEGER,
        note TEXT NOT NULL DEFAULT '', at TEXT NOT NULL, undoes INTEGER
    );
    CREATE INDEX IF NOT EXISTS round_decisions_track ON round_decisions (round, recording_id, track_id);
    """,
    # 2: what each recording is known by, its dataset and own name (labels_csv.IDENTITY_COLUMNS):
    # a number that meant another recording (another dataset in the workspace) is refused, not merged.
    """
    ALTER TABLE labels ADD COLUMN dataset TEXT NOT NULL DEFAULT '';
    ALTER TABLE labels ADD COLUMN recording_name TEXT NOT NULL DEFAULT '';
    """,
    # 3: the dataset in every key, so datasets sit side by side. SQLite changes a primary key only
    # by a new table: every row is copied, then the old table goes. The audit and the rounds learn
    # their dataset from the labels (version 2 held one dataset per recording number).
    """
    CREATE TABLE labels_keyed (
        recording_id INTEGER NOT NULL, track_id INTEGER NOT NULL, class TEXT NOT NULL DEFAULT '',
        excluded TEXT NOT NULL DEFAULT '', entry_road TEXT NOT NULL DEFAULT '', exit_road TEXT NOT NULL DEFAULT '',
        maneuver TEXT NOT NULL DEFAULT '', event_frame INTEGER, auto_maneuver TEXT NOT NULL DEFAULT '', auto_event_frame INTEGER,
        status TEXT NOT NULL DEFAULT 'auto', annotator TEXT NOT NULL DEFAULT '', updated_at TEXT NOT NULL DEFAULT '',
        note TEXT NOT NULL DEFAULT '', version INTEGER NOT NULL DEFAULT 0, needs_review INTEGER NOT NULL DEFAULT 0,
        dataset TEXT NOT NULL DEFAULT '', recording_name TEXT NOT NULL DEFAULT '',
        PRIMARY KEY (dataset, recording_id, track_id)
    );
    INSERT INTO labels_keyed SELECT recording_id, track_id, class, excluded, entry_road, exit_road, maneuver, event_frame,
        auto_maneuver, auto_event_frame, status, annotator, updated_at, note, version, needs_review, dataset, recording_name FROM labels;
    DROP TABLE labels;
    ALTER TABLE labels_keyed RENAME TO labels;
    ALTER TABLE audit ADD COLUMN dataset TEXT NOT NULL DEFAULT '';
    UPDATE audit SET dataset = COALESCE((SELECT labels.dataset FROM labels
        WHERE labels.recording_id = audit.recording_id AND labels.track_id = audit.track_id), '');
    DROP INDEX IF EXISTS audit_track;
    CREATE INDEX audit_track ON audit (dataset, recording_id, track_id);
    ALTER TABLE rounds ADD COLUMN dataset TEXT NOT NULL DEFAULT '';
    UPDATE rounds SET dataset = COALESCE((SELECT labels.dataset FROM round_tracks JOIN labels
        ON labels.recording_id = round_tracks.recording_id AND labels.track_id = round_tracks.track_id
        WHERE round_tracks.round = rounds.name LIMIT 1), '');
    """,
)
SCHEMA_VERSION: Final[int] = len(_MIGRATIONS)
"""The store version this code writes (PRAGMA user_version)."""
REKEYED_VERSION: Final[int] = 3
"""The version that keyed the labels by dataset (by a new table)."""
# Store columns in the order of the labels CSV contract.
_CSV_TO_DB: Final[dict[str, str]] = {
    "recordingId": "recording_id", "trackId": "track_id", "class": "class", "excluded": "excluded",
    "entryRoad": "entry_road", "exitRoad": "exit_road", "maneuver": "maneuver", "eventFrame": "event_frame",
    "autoManeuver": "auto_maneuver", "autoEventFrame": "auto_event_frame", "status": "status",
    "annotator": "annotator", "updatedAt": "updated_at", "note": "note",
}  # fmt: skip
_IDENTITY_TO_DB: Final[dict[str, str]] = {"dataset": "dataset", "recordingName": "recording_name"}
UNSET: Final[object] = object()
"""An ``event_frame`` argument left out (None is a value: no event frame)."""


REVIEWED_COLUMNS: Final[tuple[str, ...]] = ("maneuver", "eventFrame", "status", "annotator", "updatedAt", "note")
"""What a human decision sets on a track's labels row."""


def _identities(labels: pd.DataFrame) -> dict[int, tuple[str, str]]:
    """Each recording's (dataset, recording name) in ``labels``, where its IDENTITY_COLUMNS name one."""
    if not set(IDENTITY_COLUMNS) <= set(labels.columns) or labels.empty:
        return {}
    named = labels.drop_duplicates("recordingId")
    return {
        int(rid): (str(dataset), str(name))
        for rid, dataset, name in zip(named["recordingId"], named["dataset"], named["recordingName"], strict=True)
        if dataset or name
    }


def _named(identity: tuple[str, str]) -> str:
    dataset, name = identity
    return f"{name!r} of {dataset or 'an unnamed dataset'}"


def overlay_decisions(automatic: pd.DataFrame, stored: pd.DataFrame) -> tuple[pd.DataFrame, int]:
    """Labels with the reviewed decisions first: ``automatic`` (a labels table, as the pipeline
    makes it now) with every track the store holds a human decision for (status not auto) taking
    that decision's maneuver, event frame, status, annotator, time and note. Returns the table and
    how many decisions it took. A stored row named for another recording (IDENTITY_COLUMNS: the
    same number in another dataset) is not this recording's decision and is left out."""
    decided = stored[stored["status"] != STATUS_AUTO]
    if set(IDENTITY_COLUMNS) <= set(decided.columns) & set(automatic.columns) and len(automatic):
        named = (decided["dataset"] != "") | (decided["recordingName"] != "")
        own = (decided["dataset"] == automatic["dataset"].iloc[0]) & (decided["recordingName"] == automatic["recordingName"].iloc[0])
        decided = decided[~named | own]
    decided = decided.set_index("trackId")
    result = automatic.copy()
    taken = result["trackId"].isin(decided.index).to_numpy()
    if taken.any():
        rows = decided.loc[result.loc[taken, "trackId"]]
        for column in REVIEWED_COLUMNS:
            values = rows[column].to_numpy()
            if column == "eventFrame":
                result[column] = result[column].astype("Int64")
                result.loc[taken, column] = pd.array(values, dtype="Int64")
            else:
                result[column] = result[column].astype(object)
                result.loc[taken, column] = values
    return result, int(taken.sum())


def reviewed_decision_counts(path: Path | str, dataset: str | None = None) -> dict[int, int]:
    """Tracks with a human decision (status not auto) per recording of ``dataset`` in the store at
    ``path``; empty when there is no store there yet (none is created)."""
    if not Path(path).is_file():
        return {}
    table = LabelStore(path, dataset).table()
    counts = table[table["status"] != STATUS_AUTO].groupby("recording_id").size()
    return {int(rid): int(n) for rid, n in counts.items()}


def maneuver_decision(auto_maneuver: str, auto_event_frame: object, maneuver: str) -> dict[str, Any]:
    """What a maneuver key (s, l, r, t, k on the Review page) decides for a track, as
    :meth:`LabelStore.decide` arguments: the automatic maneuver again is an accept (its event frame
    back too); ``unknown`` has no event frame (GTL gives none); any other maneuver is a correction
    that keeps the event frame."""
    if maneuver == auto_maneuver:
        return {"status": STATUS_ACCEPTED, "maneuver": maneuver, "event_frame": sqlite_value(auto_event_frame)}
    if maneuver == MANEUVER_UNKNOWN:
        return {"status": STATUS_CORRECTED, "maneuver": maneuver, "event_frame": None}
    return {"status": STATUS_CORRECTED, "maneuver": maneuver}


def with_change(
    values: dict[str, Any], *, status: str | None, maneuver: str | None, event_frame: object, note: str | None
) -> dict[str, Any]:
    """``values`` (status, maneuver, event_frame, note and any others) with a decision's change:
    what is given replaces what is there; a maneuver or event frame without a status is a
    correction (``event_frame`` left as :data:`UNSET` keeps the frame)."""
    new = dict(values)
    if maneuver is not None:
        new["maneuver"] = maneuver
    if event_frame is not UNSET:
        new["event_frame"] = sqlite_value(event_frame)
    if note is not None:
        new["note"] = note
    if status is not None:
        new["status"] = status
    elif maneuver is not None or event_frame is not UNSET:
        new["status"] = STATUS_CORRECTED
    return new


class StaleEditError(IntentError):
    """Someone saved the track after the version this edit was based on."""

    def __init__(self, recording_id: int, track_id: int, current: dict[str, Any]) -> None:
        self.current = current
        who = current.get("annotator") or "someone"
        super().__init__(
            f"Track {track_id} of recording {recording_id:02d} was changed by {who} at {current.get('updated_at') or 'an unknown time'} "
            f"(now {current.get('status')}, maneuver {current.get('maneuver') or '–'}): your change was not saved; review the current value."
        )


@dataclass(frozen=True)
class TrackLabel:
    """One track's row in the label store, with its version."""

    recording_id: int
    track_id: int
    values: dict[str, Any]

    @property
    def version(self) -> int:
        return int(self.values["version"])


def now_text() -> str:
    """This moment as the store writes it (UTC, ISO 8601, whole seconds)."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def _text(value: Any) -> str | None:
    return None if value is None else str(value)


def write_audit(
    connection: sqlite3.Connection,
    decision: str,
    key: tuple[int, int],
    at: str,
    annotator: str,
    field: str,
    old: Any,
    new: Any,
    *,
    dataset: str,
) -> None:
    """The one way an audit row is written (``key``: recording and track of ``dataset``)."""
    connection.execute(
        "INSERT INTO audit (decision, dataset, recording_id, track_id, at, annotator, field, old, new) VALUES (?,?,?,?,?,?,?,?,?)",
        (decision, dataset, *key, at, annotator, field, _text(old), _text(new)),
    )


FUTURE_TOLERANCE_S: Final[float] = 300.0
"""How far ahead of this machine's clock an imported decision may be dated (clocks drift)."""


def _parse_time(text: str) -> datetime | None:
    try:
        parsed = datetime.fromisoformat(text)
    except (TypeError, ValueError):
        return None
    return parsed if parsed.tzinfo is not None else parsed.replace(tzinfo=UTC)


DECISION_FIELDS: Final[tuple[str, ...]] = ("maneuver", "event_frame", "status", "note")
"""The fields a person decides; a save that changes none of them writes nothing."""


@dataclass
class ImportReport:
    """What :meth:`LabelStore.import_csv` did (or, in a dry run, would do)."""

    written: int = 0
    unchanged: int = 0
    kept_newer: list[tuple[int, int]] = field(default_factory=list)
    changes: list[dict[str, Any]] = field(default_factory=list)
    dry_run: bool = False
    future_dated: list[tuple[int, str]] = field(default_factory=list)
    """(CSV line, updatedAt) of the rows refused for a time ahead of this machine's clock."""
    taken_as_now: int = 0
    """Rows dated in the future that ``overwrite`` took, at the import's own time."""

    def summary(self) -> str:
        verb = "would write" if self.dry_run else "wrote"
        text = f"{verb} {self.written} track(s), {self.unchanged} unchanged"
        if self.kept_newer:
            text += f"; kept {len(self.kept_newer)} newer decision(s); use --overwrite to replace them"
        if self.future_dated:
            line, stamp = self.future_dated[0]
            text += (
                f"; refused {len(self.future_dated)} row(s) dated in the future (line {line}: updatedAt {stamp}, more than "
                f"{FUTURE_TOLERANCE_S // 60:.0f} min ahead of this machine's clock): correct the time or use --overwrite to take "
                "them at the import's time"
            )
        if self.taken_as_now:
            text += f"; {self.taken_as_now} row(s) dated in the future were taken at the import's time"
        return text


def _schema_version(connection: sqlite3.Connection) -> int:
    return int(connection.execute("PRAGMA user_version").fetchone()[0])


def _holds_unnamed(connection: sqlite3.Connection) -> bool:
    """Whether the labels hold rows of no dataset (from before the store kept datasets)."""
    return connection.execute("SELECT 1 FROM labels WHERE dataset = '' LIMIT 1").fetchone() is not None


def sqlite_value(value: Any) -> Any:
    """Python scalars for SQLite: NaN/NA become NULL, numpy ints become int."""
    if value is None or value is pd.NA or (isinstance(value, float) and np.isnan(value)):
        return None
    if isinstance(value, np.integer):
        return int(value)
    return value


WAIT_S: Final[float] = 10.0
"""How long a read or a decision waits for another process's write (SQLite's busy timeout)."""
IMPORT_WAIT_S: Final[float] = 300.0
"""How long an import waits for another one: imports queue behind each other instead of failing."""
HOLDER_SUFFIX: Final[str] = ".holder"
"""Beside the store while a long write (an import) runs: who holds the write lock, for the message
another process gets when it cannot wait any longer."""


class LabelStoreError(IntentError):
    """The label store file cannot be read or written: locked, read-only, damaged or not a store."""


def _store_fault(path: Path, error: Exception) -> LabelStoreError:
    """One sentence for a SQLite failure on the store at ``path``: what, where, what to do."""
    text = str(getattr(error, "__cause__", None) or error) if "Execution failed" in str(error) else str(error)
    if "locked" in text or "busy" in text:
        holder = Path(str(path) + HOLDER_SUFFIX)
        who = holder.read_text(encoding="utf-8", errors="replace").strip() if holder.is_file() else ""
        held_by = f" by {who}" if who else " by another process (an import from the command line, or a second app)"
        return LabelStoreError(
            f"Label store {path} is busy: its write lock is held{held_by}; nothing was saved, try again when it is done."
        )
    if "readonly" in text or "read-only" in text:
        return LabelStoreError(
            f"Label store {path} is read-only (its file, folder or disk): nothing was saved; make it writable and retry."
        )
    if "malformed" in text or "not a database" in text or "file is encrypted" in text:
        return LabelStoreError(
            f"Label store {path} is damaged ({text}): nothing was read or written; restore it from a backup, or move it away to start a new store."
        )
    return LabelStoreError(f"Label store {path} cannot be used ({text}): nothing was saved.")


class LabelStore:
    """Labels of any number of recordings in one SQLite file. Safe for several processes. Every
    SQLite failure reaches the caller as one LabelStoreError sentence."""

    def __init__(self, path: Path | str, dataset: str | None = None) -> None:
        """Open (or create) the store at ``path`` for ``dataset``'s labels. Without a dataset it is
        the store's only one (the labels written name it where the store holds none yet); a store
        holding several refuses the operations that need one, naming them."""
        self.path = Path(path)
        self._dataset = dataset or None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.is_file() and self.path.stat().st_size == 0:
            # A store that was ever used has its tables: an empty file is a lost one, not a new one.
            raise LabelStoreError(
                f"Label store {self.path} is an empty file (0 bytes), not a new store: move it away to start a new one, "
                "or put the backup of the store in its place."
            )
        with self._connect() as connection:
            connection.execute("PRAGMA journal_mode=WAL")
            connection.executescript(_SCHEMA)
            version = _schema_version(connection)
            # A store of this version is looked at in the same connection; an older one after its migration.
            unnamed = version != SCHEMA_VERSION or _holds_unnamed(connection)
        self._migrate(version)
        if unnamed:
            self._adopt_unnamed()

    def datasets(self) -> list[str]:
        """The datasets whose labels this store holds (sorted; rows from before datasets were kept are not named)."""
        with self._connect() as connection:
            return [str(row[0]) for row in connection.execute("SELECT DISTINCT dataset FROM labels WHERE dataset != '' ORDER BY dataset")]

    @property
    def dataset(self) -> str:
        """The dataset this store is open for: the one given, else the store's only one (``""`` while it
        holds none); a LabelStoreError when it holds several and none was given."""
        if self._dataset is None:
            named = self.datasets()
            if len(named) > 1:
                raise LabelStoreError(
                    f"Label store {self.path} holds the labels of {len(named)} datasets ({', '.join(named)}): "
                    "name the one to use (--dataset, or --data with its folder)."
                )
            if named:
                self._dataset = named[0]
        return self._dataset or ""

    def _adopt_unnamed(self) -> None:
        """Rows from before the store kept datasets (version 0 and 1, and not yet claimed under 2)
        belong to the one dataset such a store could hold: the store's only named one, else the one
        it is opened for. A read-only store keeps them as they are (they show in no dataset)."""
        with self._connect() as connection:
            if not _holds_unnamed(connection):
                return
        named = self.datasets()
        if not named:
            owner = self._dataset
        elif len(named) == 1 and self._dataset in (None, named[0]):
            owner = named[0]
        else:
            return  # another dataset is named besides: whose the rows are is not known
        if owner is None:
            return
        with contextlib.suppress(LabelStoreError), self.transaction() as connection:
            connection.execute("UPDATE OR IGNORE labels SET dataset=? WHERE dataset=''", (owner,))
            connection.execute("UPDATE audit SET dataset=? WHERE dataset=''", (owner,))
            connection.execute("UPDATE rounds SET dataset=? WHERE dataset=''", (owner,))

    def _migrate(self, version: int) -> None:
        """Take the store from ``version`` to :data:`SCHEMA_VERSION`, one step a transaction; refuse a newer one."""
        if version > SCHEMA_VERSION:
            raise LabelStoreError(
                f"Label store {self.path} is of version {version}, made by a newer INTENT Studio (this one reads up to "
                f"version {SCHEMA_VERSION}): nothing was read or written; update INTENT Studio to open it."
            )
        for step in range(version, SCHEMA_VERSION):
            with self.transaction() as connection:
                # Read again under the write lock: another process may have taken this step meanwhile.
                if _schema_version(connection) == step:
                    for statement in filter(str.strip, _MIGRATIONS[step].split(";")):
                        connection.execute(statement)
                    connection.execute(f"PRAGMA user_version = {step + 1}")
        if version < REKEYED_VERSION <= SCHEMA_VERSION:
            # Version 3 copied the labels into a new table: give the old one's pages back, so the
            # file holds no stale copy of every label.
            with contextlib.suppress(LabelStoreError), self._connect() as connection:
                connection.execute("VACUUM")

    def reading(self) -> contextlib.AbstractContextManager[sqlite3.Connection]:
        """A connection for reads (its failures are one LabelStoreError sentence)."""
        return self._connect()

    @contextmanager
    def _connect(self, wait_s: float | None = None) -> Iterator[sqlite3.Connection]:
        try:
            connection = sqlite3.connect(self.path, timeout=WAIT_S if wait_s is None else wait_s, isolation_level=None)
        except sqlite3.Error as error:
            raise _store_fault(self.path, error) from None
        connection.row_factory = sqlite3.Row
        try:
            yield connection
        except (sqlite3.Error, pd.errors.DatabaseError) as error:
            raise _store_fault(self.path, error) from None
        finally:
            connection.close()

    @contextmanager
    def _long_write(self, wait_s: float) -> Iterator[sqlite3.Connection]:
        """A write transaction that may take a while (an import): it waits ``wait_s`` for another
        one, and names this process beside the store while it holds the lock."""
        holder = Path(str(self.path) + HOLDER_SUFFIX)
        with self._connect(wait_s=wait_s) as connection:
            connection.execute("BEGIN IMMEDIATE")
            with contextlib.suppress(OSError):  # a read-only folder: the message says "another process" instead
                holder.write_text(f"process {os.getpid()} ({' '.join(sys.argv[:3])[:120]})", encoding="utf-8")
            try:
                yield connection
            finally:
                holder.unlink(missing_ok=True)

    # Reading ---------------------------------------------------------------------------------

    def get(self, recording_id: int, track_id: int) -> TrackLabel:
        with self._connect() as connection:
            return TrackLabel(recording_id, track_id, self.row_in(connection, recording_id, track_id))

    def row_in(self, connection: sqlite3.Connection, recording_id: int, track_id: int) -> dict[str, Any]:
        """The store's row of one track, or one sentence when the store does not hold it."""
        row = connection.execute(
            "SELECT * FROM labels WHERE dataset=? AND recording_id=? AND track_id=?", (self.dataset, recording_id, track_id)
        ).fetchone()
        if row is None:
            raise IntentError(f"Track {track_id} of recording {recording_id:02d} is not in the label store {self.path}.")
        return dict(row)

    def table(self, recording_id: int | None = None) -> pd.DataFrame:
        """All store columns (snake_case) plus version and needs_review, sorted."""
        query = (
            "SELECT * FROM labels WHERE dataset=?"
            + (" AND recording_id=?" if recording_id is not None else "")
            + " ORDER BY recording_id, track_id"
        )
        params = (self.dataset,) if recording_id is None else (self.dataset, recording_id)
        with self._connect() as connection:
            frame = pd.read_sql_query(query, connection, params=params)
        for column in ("event_frame", "auto_event_frame"):
            frame[column] = frame[column].astype("Int64")
        return frame

    def labels(self, recording_id: int | None = None) -> pd.DataFrame:
        """The labels CSV table (contract columns, then IDENTITY_COLUMNS) of one recording or of all."""
        frame = self.table(recording_id)
        names = {db: csv for csv, db in (*_CSV_TO_DB.items(), *_IDENTITY_TO_DB.items())}
        labels = frame.rename(columns=names)[[*LABEL_COLUMNS, *IDENTITY_COLUMNS]]
        for column in ("eventFrame", "autoEventFrame"):
            labels[column] = labels[column].astype("Int64")
        return labels

    def audit(self, recording_id: int | None = None, track_id: int | None = None) -> pd.DataFrame:
        """The audit rows of this store's dataset (of one recording, or one track), oldest first."""
        clauses: list[str] = ["dataset=?"]
        params: list[object] = [self.dataset]
        if recording_id is not None:
            clauses.append("recording_id=?")
            params.append(recording_id)
        if track_id is not None:
            clauses.append("track_id=?")
            params.append(track_id)
        with self._connect() as connection:
            return pd.read_sql_query(f"SELECT * FROM audit WHERE {' AND '.join(clauses)} ORDER BY id", connection, params=params)

    def annotators(self) -> list[str]:
        """Everyone who has made a decision in this store, most recent first."""
        with self._connect() as connection:
            rows = connection.execute(
                # " & " joins the two names of a round's agreed label: a pair, not a person.
                "SELECT annotator, MAX(id) AS last FROM audit WHERE annotator != '' AND annotator NOT LIKE '% & %'"
                " GROUP BY annotator ORDER BY last DESC"
            ).fetchall()
        return [str(row["annotator"]) for row in rows]

    def progress(self, recording_id: int | None = None) -> pd.DataFrame:
        """Per recording: tracks to review (not excluded), reviewed (status not auto), flagged."""
        frame = self.table(recording_id)
        frame = frame[frame["excluded"] == EXCLUDED_NONE]
        grouped = frame.groupby("recording_id")
        return pd.DataFrame(
            {
                "total": grouped.size(),
                "reviewed": grouped["status"].apply(lambda s: int((s != STATUS_AUTO).sum())),
                "needs_review": grouped["needs_review"].sum(),
            }
        )

    # Writing ---------------------------------------------------------------------------------

    def _claim(self, connection: sqlite3.Connection, recording_id: int, identity: tuple[str, str], where: str = "") -> None:
        """Refuse labels of ``identity`` (dataset, recording name) that are not of this store's
        dataset, or that name another recording than the one the dataset's number holds; rows from
        before the store knew names take this one's. A store opened without a dataset is opened for
        the labels' dataset."""
        dataset, name = identity
        if dataset and self._dataset is None:
            self._dataset = dataset
        if dataset and dataset != self.dataset:
            raise LabelStoreError(
                f"{where}recording {recording_id:02d} is {_named(identity)}, but the label store {self.path} is open for the "
                f"{self.dataset or 'unnamed'} labels: nothing was changed; open it for {dataset} (--dataset {dataset}, or --data with its folder)."
            )
        held = connection.execute(
            "SELECT DISTINCT recording_name FROM labels WHERE dataset=? AND recording_id=? AND recording_name != ''",
            (self.dataset, recording_id),
        ).fetchall()
        other = next((str(row[0]) for row in held if name and str(row[0]) != name), None)
        if other is not None:
            raise LabelStoreError(
                f"{where}recording {recording_id:02d} is {_named(identity)}, but the label store {self.path} holds recording "
                f"{recording_id:02d} of {self.dataset} as {other!r}: nothing was changed; a renamed or replaced recording "
                "needs a workspace of its own (--workspace, or INTENT_WORKSPACE for the app)."
            )
        if name:
            connection.execute(
                "UPDATE labels SET recording_name=? WHERE dataset=? AND recording_id=? AND recording_name=''",
                (name, self.dataset, recording_id),
            )

    def import_auto(self, labels: pd.DataFrame) -> dict[str, int]:
        """Take the pipeline's labels (LABEL_COLUMNS, status auto) without overwriting human
        decisions. Returns counts of inserted, updated and flagged tracks."""
        counts = {"inserted": 0, "updated": 0, "flagged": 0}
        now = now_text()
        identities = _identities(labels)
        with self._long_write(WAIT_S) as connection:  # a page opening waits no longer than a decision
            for recording_id, identity in identities.items():
                self._claim(connection, recording_id, identity)
            dataset = self.dataset  # resolved once: the claims above may have named it
            existing = (
                {
                    (row["recording_id"], row["track_id"]): dict(row)
                    for row in connection.execute(
                        f"SELECT * FROM labels WHERE dataset=? AND recording_id IN ({','.join('?' * labels['recordingId'].nunique())})",
                        [dataset, *(int(r) for r in labels["recordingId"].unique())],
                    )
                }
                if len(labels)
                else {}
            )
            for record in labels.to_dict("records"):
                key = (int(record["recordingId"]), int(record["trackId"]))
                auto_maneuver, auto_event = record["autoManeuver"], sqlite_value(record["autoEventFrame"])
                structural = {
                    "class": record["class"],
                    "excluded": record["excluded"],
                    "entry_road": record["entryRoad"],
                    "exit_road": record["exitRoad"],
                }
                old = existing.get(key)
                if old is None:
                    connection.execute(
                        "INSERT INTO labels (recording_id, track_id, class, excluded, entry_road, exit_road, maneuver, event_frame,"
                        " auto_maneuver, auto_event_frame, status, dataset, recording_name) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                        (*key, *structural.values(), auto_maneuver, auto_event, auto_maneuver, auto_event, STATUS_AUTO,
                         dataset, identities.get(key[0], ("", ""))[1]),
                    )  # fmt: skip
                    counts["inserted"] += 1
                    continue
                changed_auto = old["auto_maneuver"] != auto_maneuver or old["auto_event_frame"] != auto_event
                if not changed_auto and all(old[k] == v for k, v in structural.items()):
                    continue
                if old["status"] == STATUS_AUTO:
                    connection.execute(
                        "UPDATE labels SET class=?, excluded=?, entry_road=?, exit_road=?, maneuver=?, event_frame=?, auto_maneuver=?,"
                        " auto_event_frame=?, version=version+1 WHERE dataset=? AND recording_id=? AND track_id=?",
                        (*structural.values(), auto_maneuver, auto_event, auto_maneuver, auto_event, dataset, *key),
                    )
                else:
                    flag = 1 if changed_auto else old["needs_review"]
                    connection.execute(
                        "UPDATE labels SET class=?, excluded=?, entry_road=?, exit_road=?, auto_maneuver=?, auto_event_frame=?,"
                        " needs_review=?, version=version+1 WHERE dataset=? AND recording_id=? AND track_id=?",
                        (*structural.values(), auto_maneuver, auto_event, flag, dataset, *key),
                    )
                    counts["flagged"] += int(changed_auto)
                if changed_auto:
                    decision = uuid.uuid4().hex
                    for name, before, after in (
                        ("auto_maneuver", old["auto_maneuver"], auto_maneuver),
                        ("auto_event_frame", old["auto_event_frame"], auto_event),
                    ):
                        if before != after:
                            write_audit(connection, decision, key, now, "pipeline", name, before, after, dataset=dataset)
                counts["updated"] += 1
            connection.execute("COMMIT")
        return counts

    def decide(
        self,
        recording_id: int,
        track_id: int,
        *,
        expected_version: int,
        annotator: str,
        status: str | None = None,
        maneuver: str | None = None,
        event_frame: object = UNSET,
        note: str | None = None,
    ) -> TrackLabel:
        """Save a decision on one track, based on ``expected_version`` (optimistic locking).

        ``status`` accepted keeps the current maneuver; corrected needs ``maneuver``; a note alone
        keeps the status. Every changed field goes to the audit with one decision id.
        """
        if status is not None and status not in STATUSES:
            raise ValueError(f"status must be one of {', '.join(STATUSES)}, got {status!r}")
        if maneuver is not None and maneuver not in MANEUVERS:
            raise ValueError(f"maneuver must be one of {', '.join(MANEUVERS)}, got {maneuver!r}")
        if not annotator.strip():
            raise IntentError("Enter your annotator name in the sidebar first: every decision is stored with it.")
        with self.transaction() as connection:
            return self.decide_in(
                connection, recording_id, track_id, expected_version, annotator.strip(), now_text(),
                status=status, maneuver=maneuver, event_frame=event_frame, note=note,
            )  # fmt: skip

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """One write transaction: committed when the block ends, rolled back when it raises."""
        with self._connect() as connection:
            connection.execute("BEGIN IMMEDIATE")
            try:
                yield connection
            except BaseException:
                connection.execute("ROLLBACK")
                raise
            connection.execute("COMMIT")

    def decide_in(
        self,
        connection: sqlite3.Connection,
        recording_id: int,
        track_id: int,
        expected_version: int,
        annotator: str,
        now: str,
        *,
        status: str | None,
        maneuver: str | None,
        event_frame: object,
        note: str | None,
    ) -> TrackLabel:
        """:meth:`decide`'s writes, inside the caller's transaction."""
        current = self.row_in(connection, recording_id, track_id)
        if current["version"] != expected_version:
            raise StaleEditError(recording_id, track_id, current)
        new = with_change(current, status=status, maneuver=maneuver, event_frame=event_frame, note=note)
        if new["status"] == STATUS_AUTO:
            new["annotator"], new["updated_at"] = "", ""
        else:
            new["annotator"], new["updated_at"] = annotator, now
        if all(current[name] == new[name] for name in DECISION_FIELDS) and not current["needs_review"]:
            # Nothing decided changed (a second click, an unedited note): no version, no audit.
            return TrackLabel(recording_id, track_id, {**current, "decision": None})
        new["needs_review"] = 0
        new["version"] = current["version"] + 1
        columns = (*DECISION_FIELDS, "annotator", "updated_at", "needs_review", "version")
        connection.execute(
            f"UPDATE labels SET {', '.join(f'{c}=?' for c in columns)} WHERE dataset=? AND recording_id=? AND track_id=?",
            (*(new[c] for c in columns), self.dataset, recording_id, track_id),
        )
        decision = uuid.uuid4().hex
        for name in DECISION_FIELDS:
            if current[name] != new[name]:
                write_audit(
                    connection, decision, (recording_id, track_id), now, annotator, name, current[name], new[name], dataset=self.dataset
                )
        if all(current[name] == new[name] for name in DECISION_FIELDS):
            write_audit(connection, decision, (recording_id, track_id), now, annotator, "needs_review", 1, 0, dataset=self.dataset)
        return TrackLabel(recording_id, track_id, {**new, "decision": decision})

    def undo_last(self, annotator: str) -> TrackLabel | None:
        """Revert ``annotator``'s most recent decision (its audit rows), as a new decision, in one
        transaction with the undo row that marks it undone (a crash leaves neither)."""
        annotator = annotator.strip()
        now = now_text()
        with self.transaction() as connection:
            last = connection.execute(
                "SELECT decision, recording_id, track_id FROM audit WHERE dataset=? AND annotator=? AND field IN ('maneuver','event_frame','status','note')"
                " AND decision NOT IN (SELECT new FROM audit WHERE field='undo') AND decision NOT IN (SELECT old FROM audit WHERE field='undo')"
                " ORDER BY id DESC LIMIT 1",
                (self.dataset, annotator),
            ).fetchone()
            if last is None:
                return None
            if not annotator:
                raise IntentError("Enter your annotator name in the sidebar first: every decision is stored with it.")
            key = (last["recording_id"], last["track_id"])
            old = {
                row["field"]: row["old"] for row in connection.execute("SELECT field, old FROM audit WHERE decision=?", (last["decision"],))
            }
            current = self.row_in(connection, *key)
            result = self.decide_in(
                connection, *key, current["version"], annotator, now,
                status=old.get("status", current["status"]),
                maneuver=old.get("maneuver"),
                event_frame=(int(old["event_frame"]) if old["event_frame"] not in (None, "") else None) if "event_frame" in old else UNSET,
                note=old.get("note"),
            )  # fmt: skip
            # The undo row marks the decision as undone even when reverting it changed nothing (someone
            # had already restored it), so the next undo goes one further back. Never NULL: the query
            # above filters with NOT IN, which a NULL would turn false for every row.
            reverting = result.values["decision"] or uuid.uuid4().hex
            write_audit(connection, uuid.uuid4().hex, key, now, annotator, "undo", reverting, last["decision"], dataset=self.dataset)
        return result

    def import_csv(
        self, labels: pd.DataFrame, *, overwrite: bool = False, dry_run: bool = False, annotator: str | None = None
    ) -> ImportReport:
        """Take the rows of a labels CSV (e.g. an export) into the store, in one transaction.

        A track whose human decision in the store is newer than the row's ``updatedAt`` is kept
        (and reported) unless ``overwrite``. Every changed field is audited, under ``annotator`` or
        else the row's own annotator. ``dry_run`` reports the changes and writes nothing.
        """
        report = ImportReport(dry_run=dry_run)
        now = now_text()
        latest = datetime.fromisoformat(now) + timedelta(seconds=FUTURE_TOLERANCE_S)
        identities = _identities(labels)
        with self._long_write(IMPORT_WAIT_S) as connection:  # a second import queues behind the first
            for recording_id, identity in identities.items():
                line = int(np.flatnonzero(labels["recordingId"].to_numpy() == recording_id)[0]) + 2
                self._claim(connection, recording_id, identity, f"Line {line} of the labels CSV: ")
            dataset = self.dataset  # resolved once: the claims above may have named it
            for line, record in enumerate(labels.to_dict("records"), start=2):  # line 1 is the header
                values = {db: sqlite_value(record[csv]) for csv, db in _CSV_TO_DB.items()}
                key = (int(values["recording_id"]), int(values["track_id"]))
                # A time ahead of the clock (a laptop set wrong) would win every later comparison:
                # it is refused, or with ``overwrite`` taken at the import's own time.
                stamped = _parse_time(values["updated_at"] or "")
                if stamped is not None and stamped > latest:
                    if not overwrite:
                        report.future_dated.append((line, str(values["updated_at"])))
                        continue
                    values["updated_at"] = now
                    report.taken_as_now += 1
                row = connection.execute(
                    "SELECT * FROM labels WHERE dataset=? AND recording_id=? AND track_id=?", (dataset, *key)
                ).fetchone()
                current = dict(row) if row is not None else None
                changed = [c for c in list(values)[2:] if current is None or current[c] != values[c]]
                if current is not None and not changed:
                    report.unchanged += 1
                    continue
                if current is not None and current["status"] != STATUS_AUTO and not overwrite:
                    stored, incoming = _parse_time(current["updated_at"]), _parse_time(values["updated_at"] or "")
                    if incoming is None or (stored is not None and stored > incoming):
                        report.kept_newer.append(key)
                        continue
                who = (annotator or "").strip() or values["annotator"] or "import"
                decision = uuid.uuid4().hex
                for name in changed:
                    before = None if current is None else current[name]
                    report.changes.append({"recordingId": key[0], "trackId": key[1], "field": name, "old": before, "new": values[name]})
                    if name in DECISION_FIELDS and not (current is None and values["status"] == STATUS_AUTO):
                        write_audit(connection, decision, key, now, who, name, before, values[name], dataset=dataset)
                if key[0] in identities and current is None:
                    values["recording_name"] = identities[key[0]][1]
                columns = list(values)
                connection.execute(
                    f"INSERT INTO labels (dataset, {', '.join(columns)}) VALUES (?, {', '.join('?' * len(columns))})"
                    f" ON CONFLICT(dataset, recording_id, track_id) DO UPDATE SET {', '.join(f'{c}=excluded.{c}' for c in columns[2:])},"
                    " version=labels.version+1, needs_review=0",
                    [dataset, *(values[c] for c in columns)],
                )
                report.written += 1
            connection.execute("ROLLBACK" if dry_run else "COMMIT")
        return report

    def track_ids(self) -> dict[int, set[int]]:
        """The tracks the store knows of its dataset, per recording."""
        with self._connect() as connection:
            rows = connection.execute("SELECT recording_id, track_id FROM labels WHERE dataset=?", (self.dataset,)).fetchall()
        known: dict[int, set[int]] = {}
        for row in rows:
            known.setdefault(int(row["recording_id"]), set()).add(int(row["track_id"]))
        return known
