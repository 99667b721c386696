"""The sample generator itself (``python -m intent_core sample``).

Each location gets recordings whose traffic is simulated (see ``traffic``), a background image
drawn from the road geometry, the roadmap of the location and a truth file with every track's
real maneuver. All randomness comes from one seeded generator per recording.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
import pandas as pd

from intent_core.data.agents import VULNERABLE_VALUES, AgentType
from intent_core.data.ind import IND_FRAME_RATE_HZ
from intent_core.data.recording import grouped_gradient, tracks_meta_from_tracks
from intent_core.data.schema import RECORDING_META_COLUMNS, TRACKS_COLUMNS, TRACKS_META_COLUMNS
from intent_core.roadmap import Roadmap, roadmap_filename
from intent_core.sample import DEFAULT_DURATION_S, DEFAULT_SEED, RECORDINGS_PER_LOCATION
from intent_core.sample.geometry import SAMPLE_LOCATIONS, Location
from intent_core.sample.render import write_background
from intent_core.sample.traffic import (
    WARMUP_S,
    AgentPlan,
    TrafficSettings,
    plan_bicycles,
    plan_parked,
    plan_pedestrians,
    plan_vehicles,
    simulate,
)

MIN_TRACK_FRAMES: Final[int] = 10
DECIMALS: Final[int] = 3
CROSSING_MARGIN_M: Final[float] = 3.0
TRUTH_COLUMNS: Final[tuple[str, ...]] = (
    "recordingId",
    "trackId",
    "class",
    "entryArm",
    "exitArm",
    "maneuver",
    "parked",
    "crossesJunction",
    "maxWaitS",
)


def truth_filename(recording_key: str) -> str:
    """The file the generator writes each agent's true maneuver to."""
    return f"{recording_key}_truth.csv"


@dataclass
class GeneratedRecording:
    """The inD tables of one generated recording and its truth table."""

    recording_meta: pd.DataFrame
    tracks_meta: pd.DataFrame
    tracks: pd.DataFrame
    truth: pd.DataFrame


def _kinematics(tracks: pd.DataFrame, frame_rate_hz: float) -> pd.DataFrame:
    """Fill velocities and accelerations from the positions, and their lon/lat components."""
    group = tracks["trackId"].to_numpy()
    x, y = tracks["xCenter"].to_numpy(), tracks["yCenter"].to_numpy()
    vx, vy = grouped_gradient(x, group) * frame_rate_hz, grouped_gradient(y, group) * frame_rate_hz
    ax, ay = grouped_gradient(vx, group) * frame_rate_hz, grouped_gradient(vy, group) * frame_rate_hz
    heading = np.radians(tracks["heading"].to_numpy())
    cos_h, sin_h = np.cos(heading), np.sin(heading)
    tracks["xVelocity"], tracks["yVelocity"] = vx, vy
    tracks["xAcceleration"], tracks["yAcceleration"] = ax, ay
    tracks["lonVelocity"], tracks["latVelocity"] = vx * cos_h + vy * sin_h, -vx * sin_h + vy * cos_h
    tracks["lonAcceleration"], tracks["latAcceleration"] = ax * cos_h + ay * sin_h, -ax * sin_h + ay * cos_h
    return tracks


def generate_recording(
    location: Location,
    recording_id: int,
    *,
    seed: int = DEFAULT_SEED,
    duration_s: float = DEFAULT_DURATION_S,
    settings: TrafficSettings | None = None,
    frame_rate_hz: float = IND_FRAME_RATE_HZ,
) -> GeneratedRecording:
    """Simulate one recording and return its inD tables plus the truth table."""
    settings = settings or TrafficSettings()
    rng = np.random.default_rng([seed, location.location_id, recording_id])
    plans: list[AgentPlan] = (
        plan_vehicles(location, rng, settings, duration_s)
        + plan_bicycles(location, rng, settings, duration_s)
        + plan_pedestrians(location, rng, settings, duration_s)
    )
    parked = plan_parked(location, rng)
    dt_s = 1.0 / frame_rate_hz
    num_frames = int(round(duration_s * frame_rate_hz))
    warmup_steps = int(round(WARMUP_S * frame_rate_hz))
    result = simulate(plans, -WARMUP_S, duration_s, dt_s)
    shown = (result.step >= warmup_steps) & (result.step < warmup_steps + num_frames)
    # Each agent's recorded steps, in order: a stable sort by agent keeps the steps ascending.
    by_agent = np.argsort(result.agent[shown], kind="stable")
    shown_frames = (result.step[shown] - warmup_steps)[by_agent].astype(np.int64)
    shown_arcs = result.arc_m[shown][by_agent]
    bounds = np.searchsorted(result.agent[shown][by_agent], np.arange(len(plans) + 1))

    pieces: list[dict[str, np.ndarray]] = []
    truth_rows: list[dict[str, object]] = []
    for agent, plan in enumerate(plans):
        frames = shown_frames[bounds[agent] : bounds[agent + 1]]
        if len(frames) < MIN_TRACK_FRAMES:
            continue
        arc = shown_arcs[bounds[agent] : bounds[agent + 1]]
        position, heading = plan.pose(arc)
        pieces.append({"frame": frames, "x": position[:, 0], "y": position[:, 1], "heading": heading, "agent": np.full(len(frames), agent)})
        vehicle_like = plan.agent_class not in ("pedestrian",)
        crosses = bool(
            vehicle_like
            and arc.min() <= plan.path.entry_end_m - CROSSING_MARGIN_M
            and arc.max() >= plan.path.exit_start_m + CROSSING_MARGIN_M
        )
        truth_rows.append(
            {
                "agent": agent,
                "class": plan.agent_class,
                "entryArm": plan.entry_arm,
                "exitArm": plan.exit_arm,
                "maneuver": plan.maneuver,
                "parked": 0,
                "crossesJunction": int(crosses),
                "maxWaitS": round(float(result.waited_s[agent]), 1),
            }
        )

    all_frames = np.arange(num_frames)
    for number, car in enumerate(parked):
        # Trackers jitter a few centimetres around a parked car; a slow wobble stands in for it.
        wobble = 0.02 * np.sin(2 * np.pi * all_frames / (frame_rate_hz * (17.0 + number)))
        agent = len(plans) + number
        pieces.append(
            {
                "frame": all_frames,
                "x": np.full(num_frames, car.position_m[0]) + wobble,
                "y": np.full(num_frames, car.position_m[1]) - wobble,
                "heading": np.full(num_frames, car.heading_deg),
                "agent": np.full(num_frames, agent),
            }
        )
        truth_rows.append(
            {
                "agent": agent,
                "class": AgentType.CAR.value,
                "entryArm": "",
                "exitArm": "",
                "maneuver": "",
                "parked": 1,
                "crossesJunction": 0,
                "maxWaitS": round(duration_s, 1),
            }
        )

    # Per-agent lookup tables, indexed by agent number, so rows are mapped without a loop.
    agent_count = len(plans) + len(parked)
    length_of = np.array([p.length_m for p in plans] + [c.length_m for c in parked], dtype=float)
    width_of = np.array([p.width_m for p in plans] + [c.width_m for c in parked], dtype=float)
    classes = {row["agent"]: row["class"] for row in truth_rows}
    vru_of = np.array([classes.get(a) in VULNERABLE_VALUES for a in range(agent_count)], dtype=bool)

    # Track ids follow the order of appearance, as in inD.
    firsts = sorted((int(piece["frame"][0]), int(piece["agent"][0])) for piece in pieces)
    track_of_agent = {agent: track for track, (_, agent) in enumerate(firsts)}
    track_lookup = np.full(agent_count, -1, dtype=np.int64)
    for agent, track in track_of_agent.items():
        track_lookup[agent] = track
    columns = {
        key: np.concatenate([piece[key] for piece in pieces]) if pieces else np.zeros(0) for key in ("frame", "x", "y", "heading", "agent")
    }
    agent_column = columns["agent"].astype(np.int64)
    track_ids = track_lookup[agent_column]
    frames_column = columns["frame"].astype(np.int64)
    order = np.lexsort((frames_column, track_ids))
    agents_sorted = agent_column[order]

    tracks = pd.DataFrame(
        {
            "recordingId": np.full(len(order), recording_id, dtype=np.int64),
            "trackId": track_ids[order],
            "frame": frames_column[order],
        }
    )
    tracks["trackLifetime"] = tracks["frame"] - tracks.groupby("trackId")["frame"].transform("min")
    tracks["xCenter"] = columns["x"][order]
    tracks["yCenter"] = columns["y"][order]
    tracks["heading"] = columns["heading"][order] % 360.0
    tracks["width"] = np.where(vru_of[agents_sorted], 0.0, width_of[agents_sorted])
    tracks["length"] = np.where(vru_of[agents_sorted], 0.0, length_of[agents_sorted])
    tracks = _kinematics(tracks, frame_rate_hz)
    tracks = tracks[[spec.name for spec in TRACKS_COLUMNS]]
    float_columns = [spec.name for spec in TRACKS_COLUMNS if spec.kind == "float"]
    # Round, then add 0.0 so that -0.0 is written as 0.0.
    tracks[float_columns] = tracks[float_columns].round(DECIMALS) + 0.0
    tracks.loc[tracks["heading"] >= 360.0, "heading"] = 0.0

    tracks_meta = tracks_meta_from_tracks(tracks, recording_id)
    agent_of_track = {track: agent for agent, track in track_of_agent.items()}
    tracks_meta["class"] = [classes[agent_of_track[t]] for t in tracks_meta["trackId"]]
    tracks_meta = tracks_meta[[spec.name for spec in TRACKS_META_COLUMNS]]

    truth = pd.DataFrame(truth_rows)
    truth["trackId"] = truth["agent"].map(track_of_agent)
    truth["recordingId"] = recording_id
    truth = truth.sort_values("trackId")[list(TRUTH_COLUMNS)].reset_index(drop=True)

    num_vrus = int(tracks_meta["class"].isin(VULNERABLE_VALUES).sum())
    recording_meta = pd.DataFrame(
        [
            {
                "recordingId": recording_id,
                "locationId": location.location_id,
                "frameRate": frame_rate_hz,
                "speedLimit": round(location.speed_limit_mps, 3),
                "weekday": ("monday", "tuesday", "wednesday", "thursday", "friday")[recording_id % 5],
                "startTime": 8 + recording_id % 9,
                "duration": round(num_frames / frame_rate_hz, 3),
                "numTracks": len(tracks_meta),
                "numVehicles": len(tracks_meta) - num_vrus,
                "numVRUs": num_vrus,
                "latLocation": location.lat_location,
                "lonLocation": location.lon_location,
                "xUtmOrigin": location.utm_origin_m[0],
                "yUtmOrigin": location.utm_origin_m[1],
                "orthoPxToMeter": location.ortho_px_to_meter,
            }
        ]
    )[[spec.name for spec in RECORDING_META_COLUMNS]]
    return GeneratedRecording(recording_meta=recording_meta, tracks_meta=tracks_meta, tracks=tracks, truth=truth)


def write_recording(recording: GeneratedRecording, out_dir: Path, key: str) -> None:
    """Write a generated recording as inD files ``<key>_*.csv`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    recording.recording_meta.to_csv(out_dir / f"{key}_recordingMeta.csv", index=False)
    recording.tracks_meta.to_csv(out_dir / f"{key}_tracksMeta.csv", index=False)
    recording.tracks.to_csv(out_dir / f"{key}_tracks.csv", index=False)
    recording.truth.to_csv(out_dir / truth_filename(key), index=False)


def generate_sample(
    out_dir: Path | str,
    *,
    seed: int = DEFAULT_SEED,
    duration_s: float = DEFAULT_DURATION_S,
    traffic_scale: float = 1.0,
    locations: tuple[Location, ...] = SAMPLE_LOCATIONS,
    recordings_per_location: int = RECORDINGS_PER_LOCATION,
    progress: object = None,
    turn_bias_scale: float = 1.0,
    turn_move_share: float = 1.0,
) -> list[int]:
    """Write the sample dataset into ``out_dir``; returns the recording ids written.

    Per location, all but the last recording are for training and the last is held out; the
    split is written to ``splits.json``. ``turn_bias_scale`` and ``turn_move_share``: see
    :class:`TrafficSettings`.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    settings = TrafficSettings(scale=traffic_scale, turn_bias_scale=turn_bias_scale, turn_move_share=turn_move_share)
    written: list[int] = []
    splits: dict[str, list[int]] = {"train": [], "test": []}
    recording_id = 1
    for location in locations:
        background = out_dir / f".background_{location.location_id}.png"
        write_background(location, background)
        location.roadmap().save(out_dir / roadmap_filename(location.location_id))
        write_location_map(location, out_dir)
        for number in range(recordings_per_location):
            key = f"{recording_id:02d}"
            recording = generate_recording(location, recording_id, seed=seed, duration_s=duration_s, settings=settings)
            write_recording(recording, out_dir, key)
            (out_dir / f"{key}_background.png").write_bytes(background.read_bytes())
            held_out = recordings_per_location > 1 and number == recordings_per_location - 1
            splits["test" if held_out else "train"].append(recording_id)
            written.append(recording_id)
            if callable(progress):
                progress(key, location, recording)
            recording_id += 1
        background.unlink()
    (out_dir / "splits.json").write_text(json.dumps(splits, indent=2) + "\n")
    return written


def location_map_path(location: Location, data_dir: Path) -> Path:
    """Where a sample location's lanelet2 map goes: ``maps/lanelets/<id>_<name>/location<id>.osm``,
    the layout of inD's own maps folder."""
    slug = "_".join(location.name.lower().replace("(", "").replace(")", "").split())
    return data_dir / "maps" / "lanelets" / f"{location.location_id}_{slug}" / f"location{location.location_id}.osm"


def write_location_map(location: Location, out_dir: Path) -> Path:
    """Write a sample location's lanelet2 map, placed like a levelX map: real lat/lon, in UTM the
    recordings' ``xUtmOrigin``/``yUtmOrigin`` away from the dataset frame."""
    from intent_core.maps.lanelet_map import MapProjection
    from intent_core.maps.lanelet_writer import write_lanelet_map
    from intent_core.sample.lanelets import location_lanelets

    path = location_map_path(location, out_dir)
    x_origin, y_origin = location.utm_origin_m
    projection = MapProjection(location.lat_location, location.lon_location, offset_origin=False, x_origin_m=x_origin, y_origin_m=y_origin)
    lines, lanelets = location_lanelets(location)
    write_lanelet_map(path, lines, lanelets, projection)
    return path


def load_truth(data_dir: Path | str, recording_id: int) -> pd.DataFrame:
    """The generator's truth table of one sample recording."""
    return pd.read_csv(Path(data_dir) / truth_filename(f"{recording_id:02d}"), keep_default_na=False)


def sample_roadmap(location_id: int) -> Roadmap:
    """The roadmap the generator ships for a sample location."""
    for location in SAMPLE_LOCATIONS:
        if location.location_id == location_id:
            return location.roadmap()
    raise ValueError(f"No sample location {location_id} (known: {', '.join(str(loc.location_id) for loc in SAMPLE_LOCATIONS)}).")
