"""A tiny fake dataset format, to prove the dataset seam: one module, registered by one call.

A toy folder holds ``scenes.json`` ({"07": {"location": 101, "fps": 25.0}, ...}) and one
``scene_<key>.csv`` per recording with t_s, agent, kind, x, y, vx, vy, yaw_rad, length, width;
kinds are the toy's own names (Auto, Lorry, Walker, Rider).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import ClassVar

import numpy as np
import pandas as pd

from intent_core.data.adapter import DatasetAdapter, RecordingSource
from intent_core.data.agents import AgentType
from intent_core.data.cache import ParsedTables, cached_parse
from intent_core.data.csvio import parse_file
from intent_core.data.recording import Recording, RecordingMeta, grouped_gradient, tracks_meta_from_tracks
from intent_core.data.schema import ColumnSpec
from intent_core.errors import DatasetFolderError

TOY_CLASS_MAP: dict[str, AgentType] = {
    "Auto": AgentType.CAR,
    "Lorry": AgentType.TRUCK_BUS,
    "Walker": AgentType.PEDESTRIAN,
    "Rider": AgentType.BICYCLE,
}
TOY_COLUMNS = (
    ColumnSpec("t_s", "float", unit="s"), ColumnSpec("agent", "int"), ColumnSpec("kind", "str"), ColumnSpec("x", "float", unit="m"),
    ColumnSpec("y", "float", unit="m"), ColumnSpec("vx", "float", unit="m/s"), ColumnSpec("vy", "float", unit="m/s"),
    ColumnSpec("yaw_rad", "float", unit="rad"), ColumnSpec("length", "float", unit="m"), ColumnSpec("width", "float", unit="m"),
)  # fmt: skip
TOY_CACHE_VERSION = 1


class ToyAdapter(DatasetAdapter):
    name: ClassVar[str] = "toy"
    title: ClassVar[str] = "Toy"
    frame_rate_hz: ClassVar[float] = 25.0
    class_map: ClassVar[dict[str, AgentType]] = TOY_CLASS_MAP
    location_names: ClassVar[dict[int, str]] = {101: "toy crossing", 102: "toy T-junction"}

    def __init__(self) -> None:
        self.parses = 0
        """How many times a scene file was parsed (the cache's test counts them)."""

    def find_recordings(self, folder: Path) -> list[RecordingSource]:
        index = Path(folder) / "scenes.json"
        if not index.is_file():
            raise DatasetFolderError(f"No toy scenes.json in {folder}.")
        scenes = json.loads(index.read_text())
        return [
            RecordingSource(self.name, key, Path(folder), {"scene": Path(folder) / f"scene_{key}.csv", "index": index})
            for key in sorted(scenes)
        ]

    def read_meta(self, source: RecordingSource) -> RecordingMeta:
        info = json.loads(source.files["index"].read_text())[source.key]
        frames = pd.read_csv(source.files["scene"], usecols=["t_s"])["t_s"]
        return RecordingMeta(
            recording_id=source.recording_id, location_id=int(info["location"]), frame_rate_hz=float(info["fps"]), speed_limit_mps=13.9,
            weekday="monday", start_time="8", duration_s=float(frames.max()), num_tracks=0, num_vehicles=0, num_vrus=0,
            lat_location=0.0, lon_location=0.0, x_utm_origin=0.0, y_utm_origin=0.0, ortho_px_to_meter=0.01,
        )  # fmt: skip

    def load(self, source: RecordingSource, cache_dir: Path | None = None) -> Recording:
        # All a new format writes is its conversion: the reader, the cache, the schema's check and
        # the agent types come from intent_core.data.
        meta = self.read_meta(source)
        path = source.files["scene"]

        def parse() -> ParsedTables:
            self.parses += 1
            rows = parse_file(path, TOY_COLUMNS, "toy")
            rows = rows.sort_values(["agent", "t_s"], kind="stable").reset_index(drop=True)
            frame = np.rint(rows["t_s"].to_numpy() * meta.frame_rate_hz).astype(np.int64)
            heading = np.degrees(rows["yaw_rad"].to_numpy()) % 360.0
            vx, vy = rows["vx"].to_numpy(), rows["vy"].to_numpy()
            group = rows["agent"].to_numpy()
            ax, ay = grouped_gradient(vx, group) * meta.frame_rate_hz, grouped_gradient(vy, group) * meta.frame_rate_hz
            cos, sin = np.cos(np.radians(heading)), np.sin(np.radians(heading))
            tracks = pd.DataFrame(
                {
                    "recordingId": meta.recording_id, "trackId": group, "frame": frame,
                    "trackLifetime": rows.groupby("agent").cumcount().to_numpy(), "xCenter": rows["x"].to_numpy(), "yCenter": rows["y"].to_numpy(),
                    "heading": heading, "width": rows["width"].to_numpy(), "length": rows["length"].to_numpy(), "xVelocity": vx,
                    "yVelocity": vy, "xAcceleration": ax, "yAcceleration": ay, "lonVelocity": vx * cos + vy * sin,
                    "latVelocity": -vx * sin + vy * cos, "lonAcceleration": ax * cos + ay * sin, "latAcceleration": -ax * sin + ay * cos,
                }
            )  # fmt: skip
            kinds = rows.groupby("agent")["kind"].first()
            return ParsedTables(tracks, tracks_meta_from_tracks(tracks, meta.recording_id).assign(**{"class": kinds.to_numpy()}))

        parsed = cached_parse(source, cache_dir, TOY_CACHE_VERSION, parse)
        return self.assemble(source, meta, parsed.tracks_meta, parsed.tracks, path, None, [])


def write_toy_folder(recordings: list[Recording], folder: Path) -> Path:
    """The recordings (inD-loaded) in the toy format, with the toy's own class names."""
    folder.mkdir(parents=True, exist_ok=True)
    toy_names = {agent.value: name for name, agent in TOY_CLASS_MAP.items()}
    scenes = {}
    for recording in recordings:
        key = f"{recording.recording_id:02d}"
        tracks = recording.tracks.merge(recording.tracks_meta[["trackId", "class"]], on="trackId")
        pd.DataFrame(
            {
                "t_s": tracks["frame"] / recording.meta.frame_rate_hz, "agent": tracks["trackId"], "kind": tracks["class"].map(toy_names),
                "x": tracks["xCenter"], "y": tracks["yCenter"], "vx": tracks["xVelocity"], "vy": tracks["yVelocity"],
                "yaw_rad": np.radians(tracks["heading"]), "length": tracks["length"], "width": tracks["width"],
            }
        ).to_csv(folder / f"scene_{key}.csv", index=False, float_format="%.17g")  # fmt: skip
        scenes[key] = {"location": recording.location_id, "fps": recording.meta.frame_rate_hz}
    (folder / "scenes.json").write_text(json.dumps(scenes))
    return folder
