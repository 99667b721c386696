"""The inD adapter: inD's facts, its files and their cross-checks.

The files are read by the shared reader (:mod:`intent_core.data.csvio`) against the canonical
columns (:mod:`intent_core.data.schema`: inD's files are those tables). What is inD's own lives
here: the file names, the frame-rate and scale bounds, the checks of one file against another
(tracks against tracksMeta, frames against the duration) and the background PNG. A validated
recording is kept by the shared parse cache (:mod:`intent_core.data.cache`), so a reload skips both
parsing and validation.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar, Final

import numpy as np
import pandas as pd

from intent_core.data.adapter import DatasetAdapter, RecordingSource
from intent_core.data.agents import AgentType, agent_types, is_vulnerable
from intent_core.data.cache import ParsedTables, cached_parse
from intent_core.data.csvio import FIRST_DATA_LINE, first_index, line_of, member, parse_file, refuse_first
from intent_core.data.recording import Recording, RecordingMeta, track_runs
from intent_core.data.schema import RECORDING_META_COLUMNS, TRACKS_COLUMNS, TRACKS_META_COLUMNS
from intent_core.errors import DataFormatError, DatasetFolderError

if TYPE_CHECKING:
    from intent_core.maps.lanelet_map import LaneletMap


IND_FRAME_RATE_HZ: Final[float] = 25.0
"""inD's nominal frame rate; the authoritative value is each recording's ``frameRate``."""
IND_BACKGROUND_SCALE_DOWN: Final[float] = 12.0
"""Scale-down factor of the official inD background images against ``orthoPxToMeter``."""
IND_CLASS_MAP: Final[dict[str, AgentType]] = {
    "car": AgentType.CAR,
    "truck_bus": AgentType.TRUCK_BUS,
    "pedestrian": AgentType.PEDESTRIAN,
    "bicycle": AgentType.BICYCLE,
}
IND_LOCATION_NAMES: Final[dict[int, str]] = {1: "Bendplatz", 2: "Frankenburg", 3: "Heckstrasse", 4: "Aseag"}
"""inD's four intersections, by locationId."""


FILE_KINDS: Final[tuple[str, ...]] = ("recordingMeta", "tracksMeta", "tracks")
BACKGROUND_KIND: Final[str] = "background"
_FILE_PATTERN: Final[re.Pattern[str]] = re.compile(r"^(\d{2})_(recordingMeta|tracksMeta|tracks)\.csv$")
_CACHE_FORMAT_VERSION: Final[int] = 4
"""inD's entries in the shared parse cache (:mod:`intent_core.data.cache`; 4: that cache's layout)."""
DOWNLOAD_DATA_FOLDER: Final[str] = "data"
"""Where a levelX download (``inD-dataset-v1.0/``) keeps its recordings, beside ``maps/``."""
# Plausible bounds: inD records at 25 Hz with orthoPxToMeter about 0.01; INTERACTION is 10 Hz.
MIN_FRAME_RATE_HZ: Final[float] = 1.0
MAX_FRAME_RATE_HZ: Final[float] = 120.0
MAX_ORTHO_PX_TO_METER: Final[float] = 1.0
MAX_RECORDING_S: Final[float] = 24 * 3600.0
"""Longest recording accepted when the meta gives no duration (inD's are about 15–20 minutes)."""
FRAME_SLACK_S: Final[float] = 1.0
"""How far past the meta's duration a frame may lie (rounding of the duration)."""
MAX_BACKGROUND_PIXELS: Final[int] = 64_000_000
"""Largest background image opened (inD's are about 1.5 megapixels); more is a decompression bomb."""
_PNG_SIGNATURE: Final[bytes] = b"\x89PNG\r\n\x1a\n"


def _check_single_recording_id(path: Path, frame: pd.DataFrame, expected: int, meta_path: Path) -> None:
    ids = frame["recordingId"].to_numpy()
    differs = ids != expected
    if differs.any():
        index = first_index(differs)
        raise DataFormatError(
            path,
            f"recordingId {ids[index]} differs from recordingId {expected} in {meta_path.name}",
            column="recordingId",
            line=line_of(index),
        )


def _parse_recording_meta(path: Path) -> RecordingMeta:
    frame = parse_file(path, RECORDING_META_COLUMNS)
    if len(frame) == 0:
        raise DataFormatError(path, "no data row (expected one row describing the recording)")
    if len(frame) > 1:
        raise DataFormatError(path, f"{len(frame)} data rows (expected exactly one)", line=line_of(1))
    row = frame.iloc[0]
    for column in ("frameRate", "orthoPxToMeter"):
        if not row[column] > 0:
            raise DataFormatError(path, f"expected a positive number, found {row[column]}", column=column, line=2)
    if not MIN_FRAME_RATE_HZ <= row["frameRate"] <= MAX_FRAME_RATE_HZ:
        raise DataFormatError(
            path, f"implausible frame rate {row['frameRate']} (expected {MIN_FRAME_RATE_HZ:g} to {MAX_FRAME_RATE_HZ:g} Hz; inD has 25)",
            column="frameRate", line=2,
        )  # fmt: skip
    if not row["orthoPxToMeter"] <= MAX_ORTHO_PX_TO_METER:
        raise DataFormatError(
            path, f"implausible {row['orthoPxToMeter']} metres per pixel (expected at most {MAX_ORTHO_PX_TO_METER:g}; inD has about 0.01)",
            column="orthoPxToMeter", line=2,
        )  # fmt: skip
    known = {spec.name for spec in RECORDING_META_COLUMNS}

    def _int_or_zero(value: object) -> int:
        number = float(value)  # type: ignore[arg-type]
        return int(number) if np.isfinite(number) else 0

    return RecordingMeta(
        recording_id=int(row["recordingId"]),
        location_id=int(row["locationId"]),
        frame_rate_hz=float(row["frameRate"]),
        speed_limit_mps=float(row["speedLimit"]),
        weekday=str(row["weekday"]),
        start_time=str(row["startTime"]),
        duration_s=float(row["duration"]),
        num_tracks=_int_or_zero(row["numTracks"]),
        num_vehicles=_int_or_zero(row["numVehicles"]),
        num_vrus=_int_or_zero(row["numVRUs"]),
        lat_location=float(row["latLocation"]),
        lon_location=float(row["lonLocation"]),
        x_utm_origin=float(row["xUtmOrigin"]),
        y_utm_origin=float(row["yUtmOrigin"]),
        ortho_px_to_meter=float(row["orthoPxToMeter"]),
        extra={key: row[key] for key in frame.columns if key not in known},
        background_scale_down=IND_BACKGROUND_SCALE_DOWN,
    )


def _parse_tracks_meta(
    path: Path, meta: RecordingMeta, meta_path: Path, class_map: dict[str, AgentType] = IND_CLASS_MAP, title: str = "inD"
) -> pd.DataFrame:
    frame = parse_file(path, TRACKS_META_COLUMNS)
    _check_single_recording_id(path, frame, meta.recording_id, meta_path)
    track_ids = frame["trackId"].to_numpy()
    order = np.argsort(track_ids, kind="stable")
    duplicated = np.zeros(len(frame), dtype=bool)
    duplicated[order[1:]] = track_ids[order[1:]] == track_ids[order[:-1]]
    if duplicated.any():
        index = first_index(duplicated)
        raise DataFormatError(
            path, f"trackId {track_ids[index]} appears twice (expected one row per track)", column="trackId", line=line_of(index)
        )
    classes = frame["class"].to_numpy()
    refuse_first(
        path,
        ~np.isin(classes, list(class_map)),
        lambda i: f"unknown class {classes[i]!r} ({title}'s classes are {', '.join(class_map)})",
        "class",
    )
    vehicle = ~is_vulnerable(agent_types(classes, class_map))
    for column in ("width", "length"):
        sizes = frame[column].to_numpy()
        refuse_first(
            path,
            vehicle & ~(sizes > 0),
            lambda i, c=column, v=sizes: f"{c} {v[i]} of a {classes[i]} (expected a positive size in metres)",  # type: ignore[misc]
            column,
        )
    initial, final, count = (frame[c].to_numpy() for c in ("initialFrame", "finalFrame", "numFrames"))
    for column, bad, expected in (
        ("finalFrame", final < initial, "at least initialFrame"),
        ("numFrames", count != final - initial + 1, "finalFrame - initialFrame + 1"),
    ):
        values = frame[column].to_numpy()
        refuse_first(path, bad, lambda i, v=values, e=expected: f"found {v[i]} (expected {e})", column)  # type: ignore[misc]
    return frame.iloc[order].reset_index(drop=True)


def _parse_tracks(
    path: Path,
    meta: RecordingMeta,
    meta_path: Path,
    tracks_meta: pd.DataFrame,
    tracks_meta_path: Path,
    class_map: dict[str, AgentType] = IND_CLASS_MAP,
) -> pd.DataFrame:
    frame = parse_file(path, TRACKS_COLUMNS)
    _check_single_recording_id(path, frame, meta.recording_id, meta_path)
    track_ids = frame["trackId"].to_numpy()
    frames = frame["frame"].to_numpy()

    negative = frames < 0
    if negative.any():
        index = first_index(negative)
        raise DataFormatError(path, f"frame {frames[index]} is negative (frames are 0-based)", column="frame", line=line_of(index))

    known_ids = tracks_meta["trackId"].to_numpy()
    unknown = ~member(track_ids, known_ids)
    if unknown.any():
        index = first_index(unknown)
        raise DataFormatError(
            path,
            f"trackId {track_ids[index]} is not listed in {tracks_meta_path.name}",
            column="trackId",
            line=line_of(index),
        )

    already_sorted = len(frame) < 2 or bool(
        np.all((track_ids[1:] > track_ids[:-1]) | ((track_ids[1:] == track_ids[:-1]) & (frames[1:] >= frames[:-1])))
    )
    order = np.arange(len(frame)) if already_sorted else np.lexsort((frames, track_ids))
    sorted_ids, sorted_frames = track_ids[order], frames[order]
    same = (sorted_ids[1:] == sorted_ids[:-1]) & (sorted_frames[1:] == sorted_frames[:-1])
    if same.any():
        # Report the later of the two rows in file order: that is the duplicate.
        pair = first_index(same)
        index = int(max(order[pair], order[pair + 1]))
        raise DataFormatError(
            path,
            f"trackId {track_ids[index]} has frame {frames[index]} twice (expected one row per track and frame)",
            column="frame",
            line=line_of(index),
        )
    vehicle_ids = tracks_meta.loc[~is_vulnerable(agent_types(tracks_meta["class"], class_map)), "trackId"].to_numpy()
    is_vehicle = member(track_ids, vehicle_ids)
    for column in ("width", "length"):
        sizes = frame[column].to_numpy()
        refuse_first(
            path,
            is_vehicle & ~(sizes > 0),
            lambda i, c=column, v=sizes: f"{c} {v[i]} of vehicle track {track_ids[i]} (expected a positive size in metres)",  # type: ignore[misc]
            column,
        )
    _check_frame_bound(path, frames, meta)
    _check_against_tracks_meta(path, sorted_ids, sorted_frames, order, tracks_meta, tracks_meta_path)
    if not already_sorted:
        frame = frame.iloc[order].reset_index(drop=True)
    return frame


def _check_frame_bound(path: Path, frames: np.ndarray, meta: RecordingMeta) -> None:
    """A frame far past the recording's end would make playback allocate for every frame up to it."""
    duration_s = meta.duration_s if np.isfinite(meta.duration_s) and meta.duration_s > 0 else MAX_RECORDING_S
    limit = int(np.ceil((min(duration_s, MAX_RECORDING_S) + FRAME_SLACK_S) * meta.frame_rate_hz))
    refuse_first(
        path, frames > limit,
        lambda i: f"frame {frames[i]} lies past the recording's end (duration {duration_s:g} s at {meta.frame_rate_hz:g} Hz: at most frame {limit})",
        "frame",
    )  # fmt: skip


def _check_against_tracks_meta(
    path: Path, sorted_ids: np.ndarray, sorted_frames: np.ndarray, order: np.ndarray, tracks_meta: pd.DataFrame, tracks_meta_path: Path
) -> None:
    """Every track of tracksMeta has rows, and its initialFrame, finalFrame and numFrames are theirs."""
    meta_ids = tracks_meta["trackId"].to_numpy()
    first_rows, last_rows = track_runs(sorted_ids)
    without_rows = ~member(meta_ids, sorted_ids[first_rows])
    refuse_first(
        tracks_meta_path,
        without_rows,
        lambda i: f"trackId {meta_ids[i]} has no rows in {path.name} (expected every listed track to have rows)",
        "trackId",
    )
    # tracks_meta is sorted by trackId, and so are the runs of the rows: they line up one to one.
    for column, actual in (
        ("initialFrame", sorted_frames[first_rows]),
        ("finalFrame", sorted_frames[last_rows]),
        ("numFrames", last_rows - first_rows + 1),
    ):
        expected = tracks_meta[column].to_numpy()
        refuse_first(
            tracks_meta_path, actual != expected,
            lambda i, c=column, e=expected, a=actual: f"trackId {meta_ids[i]} has {c} {e[i]}, but its rows in {path.name} give {a[i]}",  # type: ignore[misc]
            column,
        )  # fmt: skip


def _recording_files(folder: Path) -> dict[str, dict[str, Path]]:
    """The files of each recording in ``folder`` by key, then kind (``{"07": {"tracks": ...}}``);
    an unreadable folder holds none."""
    found: dict[str, dict[str, Path]] = {}
    try:
        entries = list(folder.iterdir())
    except OSError:
        return found
    for entry in entries:
        match = _FILE_PATTERN.match(entry.name)
        if match:
            found.setdefault(match.group(1), {})[match.group(2)] = entry
    return found


class IndAdapter(DatasetAdapter):
    """Reads the inD format (and levelXdata files with extra columns)."""

    name: ClassVar[str] = "ind"
    title: ClassVar[str] = "inD"
    frame_rate_hz: ClassVar[float] = IND_FRAME_RATE_HZ
    background_scale_down: ClassVar[float] = IND_BACKGROUND_SCALE_DOWN
    class_map: ClassVar[dict[str, AgentType]] = IND_CLASS_MAP
    location_names: ClassVar[dict[int, str]] = IND_LOCATION_NAMES

    def find_recordings(self, folder: Path) -> list[RecordingSource]:
        """The recordings in ``folder``: each ``NN_tracks.csv`` with its meta files, sorted by id."""
        folder = Path(folder)
        if not folder.exists():
            raise DatasetFolderError(f"Data folder {folder} does not exist (expected a folder of inD recordings such as 07_tracks.csv).")
        if not folder.is_dir():
            raise DatasetFolderError(f"Data path {folder} is a file, not a folder of inD recordings.")
        found = _recording_files(folder)
        if not found:
            inner = folder / DOWNLOAD_DATA_FOLDER
            if inner.is_dir() and (count := len(_recording_files(inner))):
                raise DatasetFolderError(
                    f"No inD recording in {folder}, but its subfolder {DOWNLOAD_DATA_FOLDER}/ holds {count} "
                    f"recording{'s' if count != 1 else ''} (where a download keeps them): point the data folder at {inner}.",
                    suggested_folder=inner,
                )
            raise DatasetFolderError(
                f"No inD recording in {folder} (expected files named like 07_recordingMeta.csv, 07_tracksMeta.csv, 07_tracks.csv)."
            )
        sources = []
        for key in sorted(found):
            files = {kind: found[key].get(kind, folder / f"{key}_{kind}.csv") for kind in FILE_KINDS}
            background = folder / f"{key}_background.png"
            if background.is_file():
                files[BACKGROUND_KIND] = background
            sources.append(RecordingSource(dataset=self.name, key=key, folder=folder, files=files))
        return sources

    def read_meta(self, source: RecordingSource) -> RecordingMeta:
        """The recording's ``NN_recordingMeta.csv``, validated."""
        path = source.files["recordingMeta"]
        meta = _parse_recording_meta(path)
        if meta.recording_id != source.recording_id:
            raise DataFormatError(
                path, f"recordingId {meta.recording_id} does not match the file name (expected {source.recording_id})",
                column="recordingId", line=FIRST_DATA_LINE,
            )  # fmt: skip
        return dataclasses.replace(meta, background_scale_down=self.background_scale_down)

    def map_path(self, folder: Path, location_id: int) -> Path:
        """The location's lanelet2 map under ``maps/`` in the data folder or beside it (a download's
        ``data/`` and ``maps/`` are siblings): a file ``location<L>.osm`` or ``<L>_*.osm``, or any
        ``.osm`` in a folder ``<L>_*``, with leading zeros allowed."""
        from intent_core.maps.lanelet_map import MapError

        folder = Path(folder)
        roots = [root for root in (folder / "maps", folder.parent / "maps") if root.is_dir()]
        number = rf"0*{location_id}"
        by_name = re.compile(rf"^(?:location{number}|{number}_.*)$", re.IGNORECASE)
        found = sorted({
            path for root in roots for path in root.rglob("*.osm")
            if by_name.match(path.stem) or re.match(rf"^{number}_", path.parent.name)
        })  # fmt: skip
        if len(found) == 1:
            return found[0]
        where = " or ".join(str(root) for root in roots) or f"{folder / 'maps'} or {folder.parent / 'maps'}"
        if not found:
            raise MapError(
                f"No lanelet2 map for location {location_id} in {where} (expected maps/lanelets/<NN>_<name>/location{location_id}.osm; or pass the map file)."
            )
        raise MapError(f"Several maps for location {location_id}: {', '.join(p.name for p in found)} (pass the one to use).")

    def load_map(self, folder: Path, location_id: int, map_file: Path | None = None) -> LaneletMap:
        """The location's map, projected to UTM in its zone and placed with a recording's
        ``xUtmOrigin``/``yUtmOrigin`` (every recording of a location shares them)."""
        from intent_core.maps.lanelet_map import MapError, MapProjection, load_lanelet_map

        meta = next((m for m in (self.read_meta(s) for s in self.find_recordings(folder)) if m.location_id == location_id), None)
        if meta is None:
            raise MapError(
                f"No recording of location {location_id} in {folder}: {self.title} maps are placed with a recording's xUtmOrigin/yUtmOrigin."
            )
        if not all(np.isfinite([meta.lat_location, meta.lon_location, meta.x_utm_origin, meta.y_utm_origin])):
            raise MapError(
                f"Recording {meta.recording_id:02d} has no latLocation/lonLocation/xUtmOrigin/yUtmOrigin: the map of location {location_id} cannot be placed."
            )
        projection = MapProjection(
            meta.lat_location, meta.lon_location, offset_origin=False, x_origin_m=meta.x_utm_origin, y_origin_m=meta.y_utm_origin
        )
        return load_lanelet_map(map_file or self.map_path(folder, location_id), projection)

    def load(self, source: RecordingSource, cache_dir: Path | None = None) -> Recording:
        """The whole recording, from the parse cache in ``cache_dir`` when it is fresh."""
        files = source.files
        meta_path, tracks_meta_path, tracks_path = (files[kind] for kind in FILE_KINDS)
        meta = self.read_meta(source)
        for kind in ("tracksMeta", "tracks"):
            if not files[kind].is_file():
                raise DataFormatError(files[kind], f"file not found in {source.folder} (expected it beside {meta_path.name})")

        def parse() -> ParsedTables:
            tracks_meta = _parse_tracks_meta(tracks_meta_path, meta, meta_path, self.class_map, self.title)
            return ParsedTables(_parse_tracks(tracks_path, meta, meta_path, tracks_meta, tracks_meta_path, self.class_map), tracks_meta)

        parsed = cached_parse(source, cache_dir, _CACHE_FORMAT_VERSION, parse)
        background, warnings = files.get(BACKGROUND_KIND), []
        if background is not None:
            problem = check_background(background)
            if problem is not None:
                background = None
                warnings.append(f"{files[BACKGROUND_KIND].name}: {problem}; the map is drawn without it.")
        return self.assemble(source, meta, parsed.tracks_meta, parsed.tracks, tracks_path, background, warnings)


def check_background(path: Path) -> str | None:
    """Why a background image cannot be used (empty, not a PNG, too large to open safely), or None.

    Only the header is read: the pixel count is known before a single pixel is decoded.
    """
    from PIL import Image, UnidentifiedImageError

    try:
        with path.open("rb") as handle:
            head = handle.read(len(_PNG_SIGNATURE))
        if not head:
            return "the file is empty (expected a PNG image)"
        if head != _PNG_SIGNATURE:
            return "not a PNG image"
        with Image.open(path) as image:
            width, height = image.size
    except Image.DecompressionBombError:
        return f"more than the {MAX_BACKGROUND_PIXELS:,} pixels a background may have (a decompression bomb)"
    except (OSError, UnidentifiedImageError, ValueError) as error:
        return f"not a readable PNG image ({error})"
    if width * height > MAX_BACKGROUND_PIXELS:
        return f"{width}×{height} pixels, more than the {MAX_BACKGROUND_PIXELS:,} pixels a background may have"
    return None
