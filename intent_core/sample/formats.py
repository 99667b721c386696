"""The sample traffic written in the other datasets' exact formats: INTERACTION, rounD, uniD.

The real datasets cannot be shipped, so tests and newcomers get small generated stand-ins:

- INTERACTION: ``recorded_trackfiles/<scenario>/vehicle_tracks_NNN.csv`` and
  ``pedestrian_tracks_NNN.csv`` at 10 Hz, ``maps/<scenario>.osm`` with lat/lon near (0, 0) (the
  dataset's projection), positions shifted by INTERACTION_OFFSET_M so they are positive as in
  the real files. Beside the layout, ``location_<L>.roadmap.json`` (the generator's own roadmap,
  shifted alike) and ``truth/<scenario>/vehicle_tracks_NNN_truth.csv`` (keyed by track_id).
- rounD / uniD: inD's layout (``generate_sample``), with the dataset's class names and an
  ``orthoPxToMeter`` that puts the same background image at the dataset's scale-down factor.
"""

from __future__ import annotations

from pathlib import Path
from typing import Final

import numpy as np
import pandas as pd

from intent_core.data.agents import VULNERABLE_VALUES, AgentType
from intent_core.data.ind import IND_BACKGROUND_SCALE_DOWN
from intent_core.data.interaction import (
    INTERACTION_FRAME_RATE_HZ,
    MAPS_FOLDER,
    PEDESTRIAN_COLUMNS,
    RECORDINGS_PER_LOCATION,
    TRACKS_FOLDER,
    VEHICLE_COLUMNS,
)
from intent_core.data.interaction import location_number as interaction_location_number
from intent_core.maps.lanelet_map import MapProjection
from intent_core.maps.lanelet_writer import LaneletDraft, LineDraft, write_lanelet_map
from intent_core.roadmap import HeadingRange, Road, Roadmap, roadmap_filename
from intent_core.sample import DEFAULT_SEED
from intent_core.sample.generator import TRUTH_COLUMNS, generate_recording
from intent_core.sample.geometry import SAMPLE_LOCATIONS, Location
from intent_core.sample.lanelets import location_lanelets
from intent_core.sample.traffic import TrafficSettings

INTERACTION_OFFSET_M: Final[tuple[float, float]] = (1000.0, 1000.0)
"""Added to the sample's positions: INTERACTION's map frames put their junctions near (1000, 1000)."""
INTERACTION_SCENARIOS: Final[dict[int, str]] = {101: "DR_SMP_Crossing", 102: "DR_SMP_TJunction"}
"""Sample location -> scenario name (their INTERACTION location numbers come from these names)."""
INTERACTION_DURATION_S: Final[float] = 60.0
TRUTH_FOLDER: Final[str] = "truth"
LEVELX_CLASS_NAMES: Final[dict[str, dict[str, str]]] = {
    "round": {AgentType.TRUCK_BUS.value: "truck"},
    "unid": {AgentType.TRUCK_BUS.value: "bus"},
}
"""How the sample's inD classes are named in each levelX dataset's tracksMeta."""
LEVELX_VANS_EVERY: Final[int] = 5
"""Every 5th car of a rounD/uniD fake is a van, a class inD does not have."""


def _shifted(points: np.ndarray, offset: tuple[float, float]) -> np.ndarray:
    shifted: np.ndarray = np.asarray(points, dtype=float) + np.asarray(offset)
    return shifted


def shifted_roadmap(roadmap: Roadmap, offset: tuple[float, float], location_id: int) -> Roadmap:
    """A roadmap moved by ``offset`` metres, renumbered to ``location_id``."""
    roads = [
        Road(
            id=road.id,
            polygon=tuple((round(x + offset[0], 3), round(y + offset[1], 3)) for x, y in road.polygon),
            heading=HeadingRange(road.heading.lo_deg, road.heading.hi_deg),
        )
        for road in roadmap.roads
    ]
    return Roadmap(location_id=location_id, roads=roads, extra=dict(roadmap.extra))


def _interaction_tables(tracks: pd.DataFrame, tracks_meta: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """inD-format tables of a 10 Hz recording as INTERACTION's vehicle and pedestrian files."""
    classes = tracks_meta.set_index("trackId")["class"]
    row_class = classes.reindex(tracks["trackId"]).to_numpy(dtype=object)
    vru = np.isin(row_class, VULNERABLE_VALUES)
    frame_id = tracks["frame"].to_numpy() + 1
    common = {
        "frame_id": frame_id,
        "timestamp_ms": frame_id * int(1000 / INTERACTION_FRAME_RATE_HZ),
        "x": (tracks["xCenter"].to_numpy() + INTERACTION_OFFSET_M[0]).round(3),
        "y": (tracks["yCenter"].to_numpy() + INTERACTION_OFFSET_M[1]).round(3),
        "vx": tracks["xVelocity"].to_numpy().round(3),
        "vy": tracks["yVelocity"].to_numpy().round(3),
    }
    psi = np.radians(tracks["heading"].to_numpy(dtype=float))
    vehicles = pd.DataFrame(
        {
            "track_id": tracks["trackId"].to_numpy() + 1,
            **common,
            "agent_type": np.where(row_class == AgentType.TRUCK_BUS.value, "truck", "car"),
            "psi_rad": np.arctan2(np.sin(psi), np.cos(psi)).round(3),
            "length": tracks["length"].to_numpy(),
            "width": tracks["width"].to_numpy(),
        }
    )[~vru][[spec.name for spec in VEHICLE_COLUMNS]]
    walkers = pd.DataFrame(
        {"track_id": ["P" + str(t + 1) for t in tracks["trackId"].to_numpy()], **common, "agent_type": "pedestrian/bicycle"}
    )[vru]
    return vehicles, walkers[[spec.name for spec in PEDESTRIAN_COLUMNS]]


def generate_interaction_sample(
    out_dir: Path | str,
    *,
    seed: int = DEFAULT_SEED,
    duration_s: float = INTERACTION_DURATION_S,
    locations: tuple[Location, ...] = SAMPLE_LOCATIONS,
    recordings_per_location: int = 1,
    traffic_scale: float = 1.0,
) -> list[str]:
    """Write the sample traffic as an INTERACTION folder; returns the recording keys written."""
    out_dir = Path(out_dir)
    written = []
    ordered = sorted(locations, key=lambda loc: INTERACTION_SCENARIOS[loc.location_id])
    projection = MapProjection(0.0, 0.0, offset_origin=True)
    for location in ordered:
        scenario = INTERACTION_SCENARIOS[location.location_id]
        location_number = interaction_location_number(scenario)
        lines, lanelets = location_lanelets(location)
        moved = [LineDraft(line.key, _shifted(line.points_m, INTERACTION_OFFSET_M), line.tags) for line in lines]
        write_lanelet_map(out_dir / MAPS_FOLDER / f"{scenario}.osm", moved, [LaneletDraft(**vars(d)) for d in lanelets], projection)
        shifted_roadmap(location.roadmap(), INTERACTION_OFFSET_M, location_number).save(out_dir / roadmap_filename(location_number))
        for number in range(recordings_per_location):
            generated = generate_recording(
                location, location_number * RECORDINGS_PER_LOCATION + number, seed=seed, duration_s=duration_s,
                settings=TrafficSettings(scale=traffic_scale), frame_rate_hz=INTERACTION_FRAME_RATE_HZ,
            )  # fmt: skip
            vehicles, walkers = _interaction_tables(generated.tracks, generated.tracks_meta)
            folder = out_dir / TRACKS_FOLDER / scenario
            folder.mkdir(parents=True, exist_ok=True)
            vehicles.to_csv(folder / f"vehicle_tracks_{number:03d}.csv", index=False)
            if len(walkers):
                walkers.to_csv(folder / f"pedestrian_tracks_{number:03d}.csv", index=False)
            truth = generated.truth.assign(trackId=generated.truth["trackId"] + 1)[list(TRUTH_COLUMNS)]
            truth_dir = out_dir / TRUTH_FOLDER / scenario
            truth_dir.mkdir(parents=True, exist_ok=True)
            truth.to_csv(truth_dir / f"vehicle_tracks_{number:03d}_truth.csv", index=False)
            written.append(f"{scenario}/{number:03d}")
    (out_dir / "README.txt").write_text(
        "Generated by `python -m intent_core sample --format interaction`: the project's sample traffic in the\n"
        "INTERACTION dataset's layout. Not real data.\n"
    )
    return written


def load_interaction_truth(data_dir: Path | str, key: str) -> pd.DataFrame:
    """The truth of one generated INTERACTION recording (key ``<scenario>/NNN``), keyed by trackId."""
    scenario, number = key.rsplit("/", 1)
    return pd.read_csv(Path(data_dir) / TRUTH_FOLDER / scenario / f"vehicle_tracks_{number}_truth.csv", keep_default_na=False)


def relabel_as_levelx(data_dir: Path | str, dataset: str, scale_down: float) -> None:
    """Turn a generated inD-format folder into a rounD or uniD one: the dataset's class names, some
    cars as vans, and ``orthoPxToMeter`` set so the same background fits its scale-down factor."""
    data_dir = Path(data_dir)
    names = LEVELX_CLASS_NAMES[dataset]
    for meta_path in sorted(data_dir.glob("*_tracksMeta.csv")):
        tracks_meta = pd.read_csv(meta_path)
        classes = tracks_meta["class"].replace(names)
        vans = (tracks_meta["class"] == AgentType.CAR.value) & (tracks_meta["trackId"] % LEVELX_VANS_EVERY == 0)
        tracks_meta["class"] = np.where(vans, "van", classes)
        tracks_meta.to_csv(meta_path, index=False)
    for meta_path in sorted(data_dir.glob("*_recordingMeta.csv")):
        recording_meta = pd.read_csv(meta_path)
        recording_meta["orthoPxToMeter"] = (recording_meta["orthoPxToMeter"] * IND_BACKGROUND_SCALE_DOWN / scale_down).round(6)
        recording_meta.to_csv(meta_path, index=False)
