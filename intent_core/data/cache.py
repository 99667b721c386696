"""The parse cache every adapter's ``load`` goes through (#30: not only inD's).

A recording whose files passed every check is kept as lz4 Arrow IPC (written in a quarter, read
in half the time of Parquet): its tracks and tracksMeta tables, and a few facts the adapter
computed from the rows (INTERACTION's frame rate, which the cached rows no longer show). An entry
is used only while its fingerprint, the files' sizes and modification times with the adapter's
cache version, matches; a damaged or stale entry is parsed again and rewritten, and a workspace
that cannot be written costs speed, never correctness.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Final

import pyarrow as pa
import pyarrow.feather as feather

from intent_core.fileio import atomic_write, atomic_write_text

if TYPE_CHECKING:
    import pandas as pd

    from intent_core.data.adapter import RecordingSource

CACHE_COMPRESSION: Final[str] = "lz4"
FOLDER_SIGNATURE_DEPTH: Final[int] = 2
"""The deepest subfolder :func:`folder_signature` looks into: inD's files lie in the folder itself,
INTERACTION's in a subfolder two levels down (``recorded_trackfiles/<scenario>/vehicle_tracks_000.csv``)."""
FOLDER_SIGNATURE_MAX_ENTRIES: Final[int] = 4096
"""Entries :func:`folder_signature` stats at most: a data folder pointed at a home folder costs
milliseconds, not seconds (what lies past them goes unnoticed until the server restarts)."""


@dataclass
class ParsedTables:
    """A checked recording's tables in the canonical columns, and facts computed from its rows."""

    tracks: pd.DataFrame
    tracks_meta: pd.DataFrame
    facts: dict[str, float | int | str] = field(default_factory=dict)


def cache_paths(source: RecordingSource, cache_dir: Path) -> tuple[Path, Path, Path]:
    """The entry's tracks, tracksMeta and fingerprint files: one folder per dataset and data folder,
    the file names from the recording's key (a key with a ``/``, INTERACTION's, is flattened)."""
    folder_hash = hashlib.sha1(str(source.folder.resolve()).encode()).hexdigest()[:16]
    base = cache_dir / source.dataset / folder_hash
    stem = source.key.replace("/", "__")
    return base / f"{stem}_tracks.arrow", base / f"{stem}_tracksMeta.arrow", base / f"{stem}.json"


def file_stats(source: RecordingSource) -> dict[str, list[int]]:
    """Each source file's [size, modification time in ns] by kind, sorted; [-1, -1] for a file
    that is gone (no entry matches it, so the parse that follows names the missing file)."""
    stats = {}
    for kind, path in sorted(source.files.items()):
        try:
            stat = path.stat()
        except OSError:
            stats[kind] = [-1, -1]
        else:
            stats[kind] = [stat.st_size, stat.st_mtime_ns]
    return stats


def folder_signature(folder: Path | str) -> tuple[tuple[str, int, int], ...]:
    """What changes when recordings are added to ``folder``, removed, renamed or rewritten: the
    (relative path, size, modification time in ns) of the folder and of every entry in it and in
    its subfolders down to :data:`FOLDER_SIGNATURE_DEPTH` levels, sorted; ``(("", -1, -1),)`` for
    a folder that cannot be read. A cache keyed on it lists the folder again only when it changed."""
    root = Path(folder)
    try:
        stat = root.stat()
    except OSError:
        return (("", -1, -1),)
    entries: list[tuple[str, int, int]] = [("", stat.st_size, stat.st_mtime_ns)]
    pending = [(str(root), 0)]
    while pending and len(entries) < FOLDER_SIGNATURE_MAX_ENTRIES:
        path, depth = pending.pop()
        try:
            with os.scandir(path) as found:
                for entry in found:
                    if len(entries) >= FOLDER_SIGNATURE_MAX_ENTRIES:
                        break
                    try:
                        entry_stat = entry.stat()
                        is_dir = entry.is_dir()
                    except OSError:
                        continue  # gone since it was listed
                    entries.append((os.path.relpath(entry.path, root), entry_stat.st_size, entry_stat.st_mtime_ns))
                    if is_dir and depth < FOLDER_SIGNATURE_DEPTH:
                        pending.append((entry.path, depth + 1))
        except OSError:
            continue  # an unreadable subfolder: the adapter says so if it needs it
    return tuple(sorted(entries))


def fingerprint(source: RecordingSource, version: int) -> dict[str, object]:
    """What an entry must match: the adapter's cache version, the recording's number (its rows
    hold it) and every source file's size and time."""
    return {"version": version, "recording": source.recording_id, "files": file_stats(source)}


def cached_parse(source: RecordingSource, cache_dir: Path | None, version: int, parse: Callable[[], ParsedTables]) -> ParsedTables:
    """The recording's tables from the cache in ``cache_dir`` when its entry is fresh, else from
    ``parse`` (which raises the file's one-sentence error), written to the cache for next time."""
    if cache_dir is None:
        return parse()
    paths = cache_paths(source, cache_dir)
    expected = fingerprint(source, version)
    cached = _read(paths, expected)
    if cached is not None:
        return cached
    parsed = parse()
    _write(paths, parsed, expected)
    return parsed


def _read(paths: tuple[Path, Path, Path], expected: dict[str, object]) -> ParsedTables | None:
    tracks_file, tracks_meta_file, fingerprint_file = paths
    if not fingerprint_file.is_file():
        return None
    try:
        stored = json.loads(fingerprint_file.read_text())
        if {key: stored.get(key) for key in expected} != expected:
            return None
        return ParsedTables(_read_table(tracks_file), _read_table(tracks_meta_file), dict(stored.get("facts", {})))
    except (OSError, ValueError, TypeError, AttributeError, pa.ArrowException):
        return None  # a damaged entry is rebuilt from the source


def _write(paths: tuple[Path, Path, Path], parsed: ParsedTables, expected: dict[str, object]) -> None:
    tracks_file, tracks_meta_file, fingerprint_file = paths
    with contextlib.suppress(OSError):  # a read-only workspace only costs speed
        for frame, file in ((parsed.tracks, tracks_file), (parsed.tracks_meta, tracks_meta_file)):
            table = pa.Table.from_pandas(frame, preserve_index=False)

            def write(name: str, table: pa.Table = table) -> None:
                feather.write_feather(table, name, compression=CACHE_COMPRESSION)

            atomic_write(file, write)
        # The fingerprint goes last: a crash before this line leaves no valid-looking entry.
        atomic_write_text(fingerprint_file, json.dumps({**expected, "facts": parsed.facts}))


def _read_table(path: Path) -> pd.DataFrame:
    """A cached table as a DataFrame; the Arrow buffers are freed column by column as they convert."""
    return feather.read_table(path, memory_map=False).to_pandas(split_blocks=True, self_destruct=True)
