"""The small interface every dataset adapter implements.

inD is the first adapter; rounD, exiD or SinD go beside it as further subclasses, and the rest of
the package only talks to :class:`DatasetAdapter`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from intent_core.data.recording import Recording, RecordingMeta


@dataclass(frozen=True)
class RecordingSource:
    """Where one recording's files are. ``key`` is the file prefix, e.g. ``"07"``."""

    dataset: str
    key: str
    folder: Path
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def recording_id(self) -> int:
        return int(self.key)


class DatasetAdapter(ABC):
    """Finds and loads the recordings of one dataset format."""

    name: ClassVar[str]

    @abstractmethod
    def find_recordings(self, folder: Path) -> list[RecordingSource]:
        """The recordings in ``folder``, sorted by key. Raises DatasetFolderError if none."""

    @abstractmethod
    def read_meta(self, source: RecordingSource) -> RecordingMeta:
        """Only the recording's meta (cheap: no tracks are read); raises DataFormatError."""

    @abstractmethod
    def load(self, source: RecordingSource, cache_dir: Path | None = None) -> Recording:
        """Load and validate one recording; raises DataFormatError on a broken file."""
