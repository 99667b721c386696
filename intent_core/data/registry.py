"""Every dataset adapter by name, and which one a folder holds.

Adding a dataset is one adapter module plus one line in ``_BUILT_IN`` (or a call to
:func:`register_adapter`, as a test's fake adapter does).
"""

from __future__ import annotations

from pathlib import Path

from intent_core.data.adapter import DatasetAdapter
from intent_core.data.ind import IndAdapter
from intent_core.data.interaction import InteractionAdapter
from intent_core.data.levelx import LevelXAffinity, RoundAdapter, UniDAdapter
from intent_core.errors import DatasetFolderError

_BUILT_IN: tuple[DatasetAdapter, ...] = (IndAdapter(), RoundAdapter(), UniDAdapter(), InteractionAdapter())
ADAPTERS: dict[str, DatasetAdapter] = {adapter.name: adapter for adapter in _BUILT_IN}
DEFAULT_DATASET: str = IndAdapter.name


def register_adapter(adapter: DatasetAdapter) -> None:
    """Make ``adapter`` known by its name (replacing one of the same name)."""
    ADAPTERS[adapter.name] = adapter


def dataset_names() -> tuple[str, ...]:
    """The registered datasets' names, in registration order."""
    return tuple(ADAPTERS)


def get_adapter(dataset: str = DEFAULT_DATASET) -> DatasetAdapter:
    """The adapter registered as ``dataset``; ValueError naming the known ones otherwise."""
    try:
        return ADAPTERS[dataset]
    except KeyError:
        raise ValueError(f"Unknown dataset format {dataset!r} (known: {', '.join(ADAPTERS)}).") from None


def _fit(adapter: DatasetAdapter, folder: Path) -> int:
    """How well an adapter that reads the folder fits it: the levelX family shares one layout, so
    its members are told apart (see :mod:`~intent_core.data.levelx`); any other adapter fits fully."""
    return LevelXAffinity.score(adapter, folder) if isinstance(adapter, IndAdapter) else 2


def detect_dataset(folder: Path | str) -> str:
    """The name of the dataset whose recordings ``folder`` holds; the default one's error when none does.

    Several adapters can read a levelX folder: the best fit wins, registration order breaking ties."""
    folder = Path(folder)
    _check_readable(folder)
    readers = [name for name, adapter in ADAPTERS.items() if adapter.detect(folder)]
    if readers:
        return max(readers, key=lambda name: (_fit(ADAPTERS[name], folder), -readers.index(name)))
    get_adapter(DEFAULT_DATASET).find_recordings(folder)  # raises its one-sentence DatasetFolderError
    raise DatasetFolderError(f"No recording of a known dataset ({', '.join(ADAPTERS)}) in {folder}.")


def adapter_for(folder: Path | str, dataset: str | None = None) -> DatasetAdapter:
    """The named adapter, or the one detected from ``folder``."""
    _check_readable(folder)
    return get_adapter(dataset or detect_dataset(folder))


def _check_readable(folder: Path | str) -> None:
    """A path that cannot even be looked at (too long, no permission) is one sentence, not an OSError."""
    try:
        Path(folder).stat()
    except FileNotFoundError:
        pass  # the adapter says what it expected there
    except OSError as error:
        shown = str(folder) if len(str(folder)) <= 120 else f"{str(folder)[:60]}…{str(folder)[-40:]}"
        raise DatasetFolderError(
            f"Data folder {shown} cannot be read ({error.strerror or error}): expected the path of a folder of recordings."
        ) from None
