"""Dataset access: find recordings in a folder and load them, whatever the adapter.

Every function takes ``dataset`` (a registry name); without one the dataset is detected from the
folder.
"""

from __future__ import annotations

from pathlib import Path

from intent_core.background import background_px_to_meters, meters_to_background_px
from intent_core.data.adapter import DatasetAdapter, RecordingSource
from intent_core.data.agents import AGENT_TYPE_COLUMN, AgentType
from intent_core.data.recording import Recording, RecordingMeta
from intent_core.data.registry import ADAPTERS, DEFAULT_DATASET, adapter_for, detect_dataset, get_adapter, register_adapter
from intent_core.errors import DatasetFolderError
from intent_core.workspace import Workspace


def find_recordings(folder: Path | str, dataset: str | None = None) -> list[RecordingSource]:
    """The recordings in ``folder``, sorted by id."""
    return adapter_for(folder, dataset).find_recordings(Path(folder))


def find_recording(folder: Path | str, recording_id: int | str, dataset: str | None = None) -> RecordingSource:
    """One recording of ``folder`` by id (``7`` or ``"07"``) or by key (INTERACTION's ``<scenario>/NNN``)."""
    sources = find_recordings(folder, dataset)
    by_key = isinstance(recording_id, str) and not recording_id.strip().isdigit()
    for source in sources:
        if (source.key == recording_id) if by_key else (source.recording_id == int(recording_id)):
            return source
    available = ", ".join(source.key if source.number is None else f"{source.key} ({source.recording_id})" for source in sources)
    wanted = recording_id if by_key else f"{int(recording_id):02d}"
    raise DatasetFolderError(f"No recording {wanted} in {folder} (found: {available}).")


def load_source(source: RecordingSource, workspace: Workspace | None = None, use_cache: bool = True) -> Recording:
    """Load a found recording with its own adapter, through the workspace's Arrow cache."""
    cache = (workspace or Workspace.resolve()).cache_dir if use_cache else None
    return get_adapter(source.dataset).load(source, cache)


def load_recording(
    folder: Path | str,
    recording_id: int | str,
    *,
    workspace: Workspace | Path | str | None = None,
    use_cache: bool = True,
    dataset: str | None = None,
) -> Recording:
    """Load and validate one recording, through the workspace's Arrow cache."""
    chosen = workspace if isinstance(workspace, Workspace) else Workspace.resolve(workspace)
    return load_source(find_recording(folder, recording_id, dataset), chosen, use_cache)


__all__ = [
    "ADAPTERS",
    "AGENT_TYPE_COLUMN",
    "DEFAULT_DATASET",
    "AgentType",
    "DatasetAdapter",
    "Recording",
    "RecordingMeta",
    "RecordingSource",
    "adapter_for",
    "background_px_to_meters",
    "detect_dataset",
    "find_recording",
    "find_recordings",
    "get_adapter",
    "load_recording",
    "load_source",
    "meters_to_background_px",
    "register_adapter",
]
