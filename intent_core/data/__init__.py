"""Dataset access: find recordings in a folder and load them, whatever the adapter."""

from __future__ import annotations

from pathlib import Path

from intent_core.data.adapter import DatasetAdapter, RecordingSource
from intent_core.data.ind import IndAdapter
from intent_core.data.recording import (
    Recording,
    RecordingMeta,
    background_px_to_meters,
    meters_to_background_px,
)
from intent_core.errors import DatasetFolderError
from intent_core.workspace import cache_dir

ADAPTERS: dict[str, DatasetAdapter] = {IndAdapter.name: IndAdapter()}
DEFAULT_DATASET = IndAdapter.name


def get_adapter(dataset: str = DEFAULT_DATASET) -> DatasetAdapter:
    try:
        return ADAPTERS[dataset]
    except KeyError:
        raise ValueError(f"Unknown dataset format {dataset!r} (known: {', '.join(sorted(ADAPTERS))}).") from None


def find_recordings(folder: Path | str, dataset: str = DEFAULT_DATASET) -> list[RecordingSource]:
    """The recordings in ``folder``, sorted by id."""
    return get_adapter(dataset).find_recordings(Path(folder))


def find_recording(folder: Path | str, recording_id: int | str, dataset: str = DEFAULT_DATASET) -> RecordingSource:
    """One recording of ``folder`` by id (``7`` or ``"07"``)."""
    sources = find_recordings(folder, dataset)
    wanted = int(recording_id)
    for source in sources:
        if source.recording_id == wanted:
            return source
    available = ", ".join(source.key for source in sources)
    raise DatasetFolderError(f"No recording {wanted:02d} in {folder} (found: {available}).")


def load_recording(
    folder: Path | str,
    recording_id: int | str,
    *,
    workspace: Path | str | None = None,
    use_cache: bool = True,
    dataset: str = DEFAULT_DATASET,
) -> Recording:
    """Load and validate one recording, through the workspace's Parquet cache."""
    source = find_recording(folder, recording_id, dataset)
    return get_adapter(dataset).load(source, cache_dir(workspace) if use_cache else None)


__all__ = [
    "ADAPTERS",
    "DatasetAdapter",
    "IndAdapter",
    "Recording",
    "RecordingMeta",
    "RecordingSource",
    "background_px_to_meters",
    "find_recording",
    "find_recordings",
    "get_adapter",
    "load_recording",
    "meters_to_background_px",
]
