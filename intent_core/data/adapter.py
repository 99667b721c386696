"""The small interface every dataset adapter implements, with the facts each one owns.

inD (``ind.py``), rounD and uniD (``levelx.py``) and INTERACTION (``interaction.py``) are its
subclasses; a further dataset is one more (one module and one line in
:mod:`intent_core.data.registry`), and the rest of the package only talks to
:class:`DatasetAdapter`. What an adapter gets for free: the CSV reader
(:mod:`~intent_core.data.csvio`), the parse cache (:func:`~intent_core.data.cache.cached_parse`),
and in :meth:`DatasetAdapter.assemble` the canonical schema's check
(:mod:`~intent_core.data.schema`) and the agent types from its ``class_map``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

from intent_core.data.agents import AGENT_TYPE_COLUMN, AgentType, agent_types
from intent_core.data.recording import Recording, RecordingMeta
from intent_core.data.schema import TRACKS_COLUMNS, TRACKS_META_COLUMNS, conform_table
from intent_core.errors import DatasetFolderError

if TYPE_CHECKING:
    import pandas as pd

    from intent_core.maps.lanelet_map import LaneletMap


@dataclass(frozen=True)
class RecordingSource:
    """Where one recording's files are. ``key`` is the file prefix, e.g. ``"07"``."""

    dataset: str
    key: str
    folder: Path
    files: dict[str, Path] = field(default_factory=dict)
    number: int | None = None
    """The recording id where the key is not one (INTERACTION: ``L*100 + NNN`` of key ``<scenario>/NNN``)."""

    @property
    def recording_id(self) -> int:
        """The recording's number: ``number``, else the key as an integer."""
        return self.number if self.number is not None else int(self.key)


class DatasetAdapter(ABC):
    """Finds and loads the recordings of one dataset format, and knows that format's facts."""

    name: ClassVar[str]
    """Registry name and ``--dataset`` value, e.g. ``"ind"``."""
    title: ClassVar[str]
    """Name shown to people, e.g. ``"inD"``."""
    frame_rate_hz: ClassVar[float]
    """The nominal frame rate (each recording's meta has the authoritative one)."""
    background_scale_down: ClassVar[float] = 1.0
    """Background image pixels are this many ortho pixels (inD: 12)."""
    class_map: ClassVar[Mapping[str, AgentType]]
    """The dataset's class names and the canonical agent type of each."""
    location_names: ClassVar[Mapping[int, str]] = {}
    """Human names of the dataset's locations, where it has them."""

    def location_name(self, location_id: int) -> str:
        """``location_names``' entry, else ``location <id>``."""
        return self.location_names.get(location_id, f"location {location_id}")

    def detect(self, folder: Path) -> bool:
        """Whether ``folder`` holds recordings of this format."""
        try:
            return bool(self.find_recordings(folder))
        except DatasetFolderError:
            return False

    @abstractmethod
    def find_recordings(self, folder: Path) -> list[RecordingSource]:
        """The recordings in ``folder``, sorted by key. Raises DatasetFolderError if none."""

    @abstractmethod
    def read_meta(self, source: RecordingSource) -> RecordingMeta:
        """Only the recording's meta (cheap: no tracks are read); raises DataFormatError."""

    @abstractmethod
    def load(self, source: RecordingSource, cache_dir: Path | None = None) -> Recording:
        """Load and validate one recording; raises DataFormatError on a broken file. The
        recording's tracksMeta carries the ``agentType`` column (see :mod:`~intent_core.data.agents`)."""

    def assemble(
        self,
        source: RecordingSource,
        meta: RecordingMeta,
        tracks_meta: pd.DataFrame,
        tracks: pd.DataFrame,
        tracks_file: Path,
        background_path: Path | None,
        warnings: list[str],
    ) -> Recording:
        """The loaded recording as :meth:`load` returns it: both tables checked against the
        canonical schema and given its types (a DataFormatError naming ``tracks_file`` otherwise),
        tracksMeta given its ``agentType`` column from ``class_map``, and a warning when it has no
        tracks."""
        tracks = conform_table(tracks, TRACKS_COLUMNS, tracks_file, "tracks")
        tracks_meta = conform_table(tracks_meta, TRACKS_META_COLUMNS, tracks_file, "tracksMeta")
        if tracks_meta.empty:
            warnings = [*warnings, f"{tracks_file.name}: no tracks (the recording is empty)."]
        return Recording(
            meta=meta,
            tracks_meta=tracks_meta.assign(**{AGENT_TYPE_COLUMN: agent_types(tracks_meta["class"], self.class_map)}),
            tracks=tracks,
            background_path=background_path,
            source_dir=source.folder,
            warnings=warnings,
            dataset=self.name,
            key=source.key,
        )

    def load_map(self, folder: Path, location_id: int, map_file: Path | None = None) -> LaneletMap:
        """The location's lanelet2 map in dataset metres (``map_file`` overrides where it is looked
        for); MapError when the dataset or the folder has none."""
        from intent_core.maps.lanelet_map import MapError

        raise MapError(f"The {self.title} format has no lanelet2 maps (location {location_id} in {folder}).")
