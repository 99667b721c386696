"""The INTERACTION dataset adapter, reading its published layout unchanged.

::

    DIR/recorded_trackfiles/<scenario>/vehicle_tracks_NNN.csv      (and pedestrian_tracks_NNN.csv)
    DIR/maps/<scenario>.osm                                        (lanelet2, lat/lon near 0)

- A scenario's location number comes from its name alone (:func:`location_number`, 1 to 9999), so
  adding, removing or renaming another scenario folder never moves it, nor the labels, roadmaps and
  caches keyed on it; ``vehicle_tracks_NNN.csv`` of location L is recording ``L*100 + NNN``, its
  key ``<scenario>/NNN``. Two scenarios of one folder whose names give one number are refused.
- 10 Hz; ``frame_id`` starts at 1 and becomes frame ``frame_id - 1``.
- x, y are the map's frame (UTM projector at origin (0, 0), offset by the origin), as the
  dataset's own tools project the map; ``psi_rad`` (counter-clockwise from +x) becomes heading in
  degrees. Pedestrians have no yaw: their heading is their direction of motion.
- Accelerations are the central differences of the velocities over time, per track (one-sided at
  a track's ends); lon/lat components are the velocities and accelerations rotated into the heading.
- Pedestrian track ids (``P12``) become ``PEDESTRIAN_TRACK_ID_OFFSET + 12``.
- There is no orthophoto: the background is drawn from the lanelet2 map (:mod:`intent_core.maps.render`).
"""

from __future__ import annotations

import hashlib
import json
import re
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar, Final

import numpy as np
import pandas as pd

from intent_core.constants import MAX_RECORDING_RATE_HZ, MIN_RECORDING_RATE_HZ
from intent_core.data.adapter import DatasetAdapter, RecordingSource
from intent_core.data.agents import AgentType, agent_types, is_vulnerable
from intent_core.data.cache import ParsedTables, cached_parse
from intent_core.data.csvio import first_index, line_of, parse_file, refuse_first
from intent_core.data.recording import Recording, RecordingMeta, grouped_gradient, tracks_meta_from_tracks
from intent_core.data.schema import TRACKS_COLUMNS, TRACKS_META_COLUMNS, ColumnSpec, conform_table
from intent_core.errors import DataFormatError, DatasetFolderError, IntentError
from intent_core.fileio import atomic_write_text

if TYPE_CHECKING:
    from intent_core.maps.lanelet_map import LaneletMap

INTERACTION_FRAME_RATE_HZ: Final[float] = 10.0
INTERACTION_CLASS_MAP: Final[dict[str, AgentType]] = {
    "car": AgentType.CAR,
    "truck": AgentType.TRUCK_BUS,
    "bus": AgentType.TRUCK_BUS,
    "motorcycle": AgentType.MOTORCYCLE,
    "bicycle": AgentType.BICYCLE,
    "pedestrian": AgentType.PEDESTRIAN,
    "pedestrian/bicycle": AgentType.PEDESTRIAN,
}
"""INTERACTION's ``agent_type`` values. Its pedestrian files call every track ``pedestrian/bicycle``:
they are vulnerable road users either way, excluded from training."""
RECORDINGS_PER_LOCATION: Final[int] = 100
"""Recording ids are ``location * 100 + NNN``, so a scenario holds files 000 to 099."""
LOCATION_NUMBERS: Final[int] = 9999
"""Location numbers run from 1 to this: wide enough that two of a folder's dozen or so scenarios
rarely share one (17 new names clash about once in 75; the 20 names of INTERACTION's releases do
not), small enough that recording ids stay six digits."""
PEDESTRIAN_TRACK_ID_OFFSET: Final[int] = 100_000
"""Pedestrian ``P<n>`` is track ``100000 + n``, clear of every vehicle id."""
STILL_SPEED_MPS: Final[float] = 0.2
"""Below this, a pedestrian's direction of motion is noise: the last heading is kept."""
TRACKS_FOLDER: Final[str] = "recorded_trackfiles"
MAPS_FOLDER: Final[str] = "maps"
VEHICLE_FILE: Final[re.Pattern[str]] = re.compile(r"^vehicle_tracks_(\d{3})\.csv$")
_PEDESTRIAN_ID: Final[re.Pattern[str]] = re.compile(r"^P?(\d+)$")
_MAP_CACHE_VERSION: Final[int] = 1
_TRACKS_CACHE_VERSION: Final[int] = 1
"""INTERACTION's entries in the shared parse cache (:mod:`intent_core.data.cache`)."""

VEHICLE_COLUMNS: Final[tuple[ColumnSpec, ...]] = (
    ColumnSpec("track_id", "int"),
    ColumnSpec("frame_id", "int"),
    ColumnSpec("timestamp_ms", "int"),
    ColumnSpec("agent_type", "str"),
    ColumnSpec("x", "float"),
    ColumnSpec("y", "float"),
    ColumnSpec("vx", "float"),
    ColumnSpec("vy", "float"),
    ColumnSpec("psi_rad", "float"),
    ColumnSpec("length", "float"),
    ColumnSpec("width", "float"),
)
PEDESTRIAN_COLUMNS: Final[tuple[ColumnSpec, ...]] = (
    ColumnSpec("track_id", "str"),
    ColumnSpec("frame_id", "int"),
    ColumnSpec("timestamp_ms", "int"),
    ColumnSpec("agent_type", "str"),
    ColumnSpec("x", "float"),
    ColumnSpec("y", "float"),
    ColumnSpec("vx", "float"),
    ColumnSpec("vy", "float"),
)


def location_number(scenario: str) -> int:
    """The location number of a scenario, from its name alone: 1 + (the first 8 bytes of the
    name's SHA-256, big-endian) modulo :data:`LOCATION_NUMBERS`."""
    digest = hashlib.sha256(scenario.encode("utf-8")).digest()
    return 1 + int.from_bytes(digest[:8], "big") % LOCATION_NUMBERS


def _numbered(scenarios: list[str], folder: Path) -> dict[str, int]:
    """Each scenario's location number, in name order; DatasetFolderError where two share one
    (numbering either by the other would move it whenever a folder came or went)."""
    numbers: dict[str, int] = {}
    for scenario in scenarios:
        number = location_number(scenario)
        other = next((name for name, taken in numbers.items() if taken == number), None)
        if other is not None:
            raise DatasetFolderError(
                f"Scenario folders {other!r} and {scenario!r} in {Path(folder) / TRACKS_FOLDER} both give location number {number} "
                "(a location's number comes from its folder's name): rename one of them."
            )
        numbers[scenario] = number
    return numbers


def pedestrian_file(vehicle_file: Path) -> Path:
    """The pedestrian file beside a vehicle file (same NNN)."""
    return vehicle_file.with_name(vehicle_file.name.replace("vehicle_tracks_", "pedestrian_tracks_"))


class InteractionAdapter(DatasetAdapter):
    """Reads the INTERACTION dataset's recorded track files and lanelet2 maps."""

    name: ClassVar[str] = "interaction"
    title: ClassVar[str] = "INTERACTION"
    frame_rate_hz: ClassVar[float] = INTERACTION_FRAME_RATE_HZ
    background_scale_down: ClassVar[float] = 1.0
    class_map: ClassVar[dict[str, AgentType]] = INTERACTION_CLASS_MAP

    def scenarios(self, folder: Path) -> list[str]:
        """The scenario names (folders holding a vehicle tracks file), sorted."""
        tracks = Path(folder) / TRACKS_FOLDER
        if not tracks.is_dir():
            return []
        return sorted(
            entry.name for entry in tracks.iterdir() if entry.is_dir() and any(VEHICLE_FILE.match(f.name) for f in entry.iterdir())
        )

    def __init__(self) -> None:
        self._names: dict[int, str] = {}

    def detect(self, folder: Path) -> bool:
        """Whether ``folder`` has INTERACTION's layout: then a folder that fails to read (two
        scenarios on one number, say) says why as INTERACTION, not as "no known dataset"."""
        try:
            return bool(self.scenarios(folder))
        except OSError:
            return False

    def location_name(self, location_id: int) -> str:
        """The scenario's name is the location's (known once a folder is read)."""
        return self._names.get(location_id, f"location {location_id}")

    def find_recordings(self, folder: Path) -> list[RecordingSource]:
        """Each scenario's ``vehicle_tracks_NNN.csv`` (with its pedestrian file), sorted by key."""
        folder = Path(folder)
        if not folder.is_dir():
            raise DatasetFolderError(
                f"Data folder {folder} does not exist (expected an INTERACTION folder with {TRACKS_FOLDER}/ and {MAPS_FOLDER}/)."
            )
        scenarios = self.scenarios(folder)
        if not scenarios:
            raise DatasetFolderError(
                f"No INTERACTION recording in {folder} (expected {TRACKS_FOLDER}/<scenario>/vehicle_tracks_000.csv and {MAPS_FOLDER}/<scenario>.osm)."
            )
        sources = []
        for scenario, location in _numbered(scenarios, folder).items():
            self._names[location] = scenario
            for vehicle in sorted((folder / TRACKS_FOLDER / scenario).iterdir()):
                match = VEHICLE_FILE.match(vehicle.name)
                if not match:
                    continue
                number = int(match.group(1))
                if number >= RECORDINGS_PER_LOCATION:
                    raise DatasetFolderError(
                        f"{scenario}/{vehicle.name}: file number {number} is past {RECORDINGS_PER_LOCATION - 1} "
                        f"(recording ids are location * {RECORDINGS_PER_LOCATION} + NNN)."
                    )
                files = {"vehicles": vehicle}
                if pedestrian_file(vehicle).is_file():
                    files["pedestrians"] = pedestrian_file(vehicle)
                map_path = folder / MAPS_FOLDER / f"{scenario}.osm"
                if map_path.is_file():
                    files["map"] = map_path
                sources.append(
                    RecordingSource(
                        dataset=self.name,
                        key=f"{scenario}/{number:03d}",
                        folder=folder,
                        files=files,
                        number=location * RECORDINGS_PER_LOCATION + number,
                    )
                )
        return sources

    def read_meta(self, source: RecordingSource) -> RecordingMeta:
        """The recording's ids from its path; INTERACTION has no meta file, so counts and duration wait for load."""
        location = source.recording_id // RECORDINGS_PER_LOCATION
        scenario, number = source.key.rsplit("/", 1)
        return RecordingMeta(
            recording_id=source.recording_id, location_id=location, frame_rate_hz=INTERACTION_FRAME_RATE_HZ,
            speed_limit_mps=float("nan"), weekday="", start_time="", duration_s=float("nan"),
            num_tracks=0, num_vehicles=0, num_vrus=0, lat_location=0.0, lon_location=0.0,
            x_utm_origin=0.0, y_utm_origin=0.0, ortho_px_to_meter=1.0,
            extra={"scenario": scenario, "file": number},
        )  # fmt: skip

    def map_path(self, folder: Path, location_id: int) -> Path:
        """The location's map file, ``maps/<scenario>.osm``; MapError naming it when it is missing."""
        from intent_core.maps.lanelet_map import MapError

        numbers = _numbered(self.scenarios(folder), folder)
        scenario = next((name for name, number in numbers.items() if number == location_id), None)
        if scenario is None:
            known = ", ".join(f"{number} ({name})" for name, number in numbers.items()) or "none"
            raise MapError(f"No INTERACTION location {location_id} in {folder} (its locations: {known}).")
        path = Path(folder) / MAPS_FOLDER / f"{scenario}.osm"
        if not path.is_file():
            raise MapError(f"No map for location {location_id} ({scenario}): expected {path}.")
        return path

    def load_map(self, folder: Path, location_id: int, map_file: Path | None = None) -> LaneletMap:
        """The location's map, projected as INTERACTION's tools do: UTM at origin (0, 0), offset."""
        from intent_core.maps.lanelet_map import MapProjection, load_lanelet_map

        return load_lanelet_map(map_file or self.map_path(folder, location_id), MapProjection(0.0, 0.0, offset_origin=True))

    def load(self, source: RecordingSource, cache_dir: Path | None = None) -> Recording:
        """The whole recording in canonical columns, from the parse cache in ``cache_dir`` when it is
        fresh, with the map drawn into ``cache_dir``."""
        meta = self.read_meta(source)
        vehicle_path = source.files["vehicles"]

        def parse() -> ParsedTables:
            vehicles = parse_file(vehicle_path, VEHICLE_COLUMNS, "INTERACTION")
            _check_rows(vehicle_path, vehicles, self.class_map)
            vehicles["trackId"] = vehicles["track_id"].to_numpy(dtype=np.int64)
            clash = (vehicles["trackId"].to_numpy() >= PEDESTRIAN_TRACK_ID_OFFSET) | (vehicles["trackId"].to_numpy() < 0)
            if clash.any():  # pedestrian P<n> becomes 100000 + n: a vehicle there would merge with one
                index = first_index(clash)
                raise DataFormatError(
                    vehicle_path, f"track id {int(vehicles['trackId'].iloc[index])} is outside 0-{PEDESTRIAN_TRACK_ID_OFFSET - 1} "
                    f"(ids from {PEDESTRIAN_TRACK_ID_OFFSET} on are the pedestrians')", column="track_id", line=line_of(index),
                )  # fmt: skip
            vehicles["heading"] = np.degrees(vehicles["psi_rad"].to_numpy(dtype=float)) % 360.0
            parts = [vehicles]
            if "pedestrians" in source.files:
                path = source.files["pedestrians"]
                walkers = parse_file(path, PEDESTRIAN_COLUMNS, "INTERACTION pedestrian")
                _check_rows(path, walkers, self.class_map)
                ids = walkers["track_id"].astype(str).str.strip()
                numbers = ids.str.extract(_PEDESTRIAN_ID, expand=False)
                bad = numbers.isna().to_numpy()
                if bad.any():
                    index = first_index(bad)
                    raise DataFormatError(path, f"track id {ids.iloc[index]!r} is not P<number>", column="track_id", line=line_of(index))
                walkers["trackId"] = PEDESTRIAN_TRACK_ID_OFFSET + numbers.astype(np.int64).to_numpy()
                walkers["length"] = 0.0
                walkers["width"] = 0.0
                walkers["heading"] = np.nan
                parts.append(walkers)
            rows = pd.concat(parts, ignore_index=True) if len(parts) > 1 else vehicles
            tracks, tracks_meta = _to_ind_tables(rows, meta.recording_id, vehicle_path)
            frame_rate = _frame_rate_hz(rows)
            if not MIN_RECORDING_RATE_HZ <= frame_rate <= MAX_RECORDING_RATE_HZ:
                raise DataFormatError(
                    vehicle_path, f"the timestamps imply {frame_rate:g} frames per second, outside {MIN_RECORDING_RATE_HZ:g}-{MAX_RECORDING_RATE_HZ:g} "
                    "(timestamp_ms should grow by the frame time, 100 ms at INTERACTION's 10 Hz)", column="timestamp_ms",
                )  # fmt: skip
            return ParsedTables(tracks, tracks_meta, {"frame_rate_hz": frame_rate})

        parsed = cached_parse(source, cache_dir, _TRACKS_CACHE_VERSION, parse)
        tracks, tracks_meta, frame_rate = parsed.tracks, parsed.tracks_meta, float(parsed.facts["frame_rate_hz"])
        num_vrus = int(is_vulnerable(agent_types(tracks_meta["class"], self.class_map)).sum())
        warnings: list[str] = []
        background = None
        origin = (0.0, 0.0)
        m_per_px = 1.0
        if "map" in source.files:
            try:
                background, m_per_px, origin = self._drawn_map(source.files["map"], cache_dir)
            except (IntentError, OSError) as error:
                warnings.append(f"{str(error).rstrip('.')}; the tracks are drawn on a plain canvas.")
        else:
            warnings.append(
                f"No map {Path(MAPS_FOLDER) / (source.key.rsplit('/', 1)[0] + '.osm')} in {source.folder}: the tracks are drawn on a plain canvas."
            )
        duration = (int(tracks["frame"].max()) + 1) / frame_rate if len(tracks) else 0.0
        meta = RecordingMeta(
            recording_id=meta.recording_id, location_id=meta.location_id, frame_rate_hz=frame_rate, speed_limit_mps=float("nan"),
            weekday="", start_time="", duration_s=duration, num_tracks=len(tracks_meta), num_vehicles=len(tracks_meta) - num_vrus,
            num_vrus=num_vrus, lat_location=0.0, lon_location=0.0, x_utm_origin=0.0, y_utm_origin=0.0, ortho_px_to_meter=m_per_px,
            extra=meta.extra, background_scale_down=1.0, background_origin_m=origin,
        )  # fmt: skip
        return self.assemble(source, meta, tracks_meta, tracks, vehicle_path, background, warnings)

    def _drawn_map(self, map_file: Path, cache_dir: Path | None) -> tuple[Path, float, tuple[float, float]]:
        """The map drawn as PNG (cached by the map file's size and time), its scale and origin."""
        from intent_core.maps.render import draw_lanelet_map

        stat = map_file.stat()
        key = hashlib.sha1(f"{map_file.resolve()}|{stat.st_size}|{stat.st_mtime_ns}|{_MAP_CACHE_VERSION}".encode()).hexdigest()[:16]
        folder = (cache_dir if cache_dir is not None else Path(tempfile.gettempdir()) / "intent-cache") / self.name / "maps"
        image_path, info_path = folder / f"{map_file.stem}-{key}.png", folder / f"{map_file.stem}-{key}.json"
        if image_path.is_file() and info_path.is_file():
            try:
                info = json.loads(info_path.read_text())
                return image_path, float(info["m_per_px"]), (float(info["origin_m"][0]), float(info["origin_m"][1]))
            except (OSError, ValueError, KeyError, TypeError, IndexError):
                pass  # a damaged cache entry is drawn again
        drawn = draw_lanelet_map(self.load_map(map_file.parent.parent, 0, map_file))
        folder.mkdir(parents=True, exist_ok=True)
        drawn.image.save(image_path, format="PNG", optimize=True)
        atomic_write_text(info_path, json.dumps({"m_per_px": drawn.m_per_px, "origin_m": list(drawn.origin_m)}))
        return image_path, drawn.m_per_px, drawn.origin_m


def _check_rows(path: Path, rows: pd.DataFrame, class_map: dict[str, AgentType]) -> None:
    """frame_id from 1, known agent types, positive vehicle sizes."""
    frames = rows["frame_id"].to_numpy()
    refuse_first(path, frames < 1, lambda i: f"frame_id {frames[i]} (INTERACTION's frames start at 1)", "frame_id")
    kinds = rows["agent_type"].astype(str).to_numpy(dtype=object)
    refuse_first(
        path,
        ~np.isin(kinds, list(class_map)),
        lambda i: f"unknown agent_type {kinds[i]!r} (expected one of {', '.join(class_map)})",
        "agent_type",
    )
    if "psi_rad" in rows.columns:
        vehicle = ~is_vulnerable(agent_types(kinds, class_map))
        for column in ("length", "width"):
            sizes = rows[column].to_numpy()
            refuse_first(
                path,
                vehicle & ~(sizes > 0),
                lambda i, c=column, v=sizes: f"{c} {v[i]} of a {kinds[i]} (expected a positive size in metres)",  # type: ignore[misc]
                column,
            )


def _frame_rate_hz(rows: pd.DataFrame) -> float:
    """The frame rate the timestamps give (milliseconds per frame within tracks), else 10 Hz."""
    frames, stamps, ids = (rows[c].to_numpy(dtype=np.int64) for c in ("frame_id", "timestamp_ms", "trackId"))
    order = np.lexsort((frames, ids))
    frames, stamps, ids = frames[order], stamps[order], ids[order]
    same = ids[1:] == ids[:-1]
    steps = (stamps[1:] - stamps[:-1])[same] / np.maximum(frames[1:] - frames[:-1], 1)[same]
    steps = steps[steps > 0]
    if not len(steps):
        return INTERACTION_FRAME_RATE_HZ
    return round(1000.0 / float(np.median(steps)), 3)


def _to_ind_tables(rows: pd.DataFrame, recording_id: int, path: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """INTERACTION rows (vehicles and pedestrians) as inD's tracks and tracksMeta tables."""
    track_ids = rows["trackId"].to_numpy(dtype=np.int64)
    frames = rows["frame_id"].to_numpy(dtype=np.int64) - 1
    order = np.lexsort((frames, track_ids))
    track_ids, frames = track_ids[order], frames[order]
    duplicate = (track_ids[1:] == track_ids[:-1]) & (frames[1:] == frames[:-1])
    if duplicate.any():
        index = int(order[first_index(duplicate) + 1])
        raise DataFormatError(
            path,
            f"track {track_ids[first_index(duplicate)]} has frame_id {frames[first_index(duplicate)] + 1} twice",
            column="frame_id",
            line=line_of(index),
        )
    take = rows.iloc[order].reset_index(drop=True)
    x, y = take["x"].to_numpy(dtype=float), take["y"].to_numpy(dtype=float)
    vx, vy = take["vx"].to_numpy(dtype=float), take["vy"].to_numpy(dtype=float)
    seconds = frames / INTERACTION_FRAME_RATE_HZ
    dt = grouped_gradient(seconds.astype(float), track_ids)
    safe_dt = np.where(dt > 0, dt, 1.0)
    ax = np.where(dt > 0, grouped_gradient(vx, track_ids) / safe_dt, 0.0)
    ay = np.where(dt > 0, grouped_gradient(vy, track_ids) / safe_dt, 0.0)
    heading = take["heading"].to_numpy(dtype=float)
    walking = np.isnan(heading)
    if walking.any():
        moving = np.hypot(vx, vy) > STILL_SPEED_MPS
        motion = pd.Series(np.where(walking & moving, np.degrees(np.arctan2(vy, vx)) % 360.0, np.where(walking, np.nan, heading)))
        heading = motion.groupby(track_ids).ffill().groupby(track_ids).bfill().fillna(0.0).to_numpy()
    radians = np.radians(heading)
    cos_h, sin_h = np.cos(radians), np.sin(radians)
    firsts = pd.Series(frames).groupby(track_ids).transform("min").to_numpy()
    tracks = pd.DataFrame(
        {
            "recordingId": np.full(len(take), recording_id, dtype=np.int64),
            "trackId": track_ids,
            "frame": frames,
            "trackLifetime": frames - firsts,
            "xCenter": x,
            "yCenter": y,
            "heading": heading,
            "width": take["width"].to_numpy(dtype=float),
            "length": take["length"].to_numpy(dtype=float),
            "xVelocity": vx,
            "yVelocity": vy,
            "xAcceleration": ax,
            "yAcceleration": ay,
            "lonVelocity": vx * cos_h + vy * sin_h,
            "latVelocity": -vx * sin_h + vy * cos_h,
            "lonAcceleration": ax * cos_h + ay * sin_h,
            "latAcceleration": -ax * sin_h + ay * cos_h,
        }
    )
    tracks = conform_table(tracks, TRACKS_COLUMNS, path, "tracks")  # float32 where canonical, before the cache keeps it
    tracks_meta = tracks_meta_from_tracks(tracks, recording_id)
    tracks_meta["class"] = take.groupby(track_ids, sort=True)["agent_type"].first().astype(str).to_numpy(dtype=object)
    tracks_meta = tracks_meta[[spec.name for spec in TRACKS_META_COLUMNS]]
    return tracks, tracks_meta
