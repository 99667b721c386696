"""The same junction's roadmap drawn another way: what a model meets at a junction whose roads
someone else drew (#28). RLA labels every variation the same (the headings tell the directions
apart), so only the inputs that read the roads' geometry can change.

- :func:`moved`: every polygon off by a few decimetres, as a hand-drawn road is against the lanes;
- :func:`one_polygon_per_arm`: each arm's two directions drawn as one polygon (the hull of both),
  as the paper's boxes per road were;
- :func:`cut_back`: every polygon ending at the junction's edge, as an annotator who leaves the
  junction's box undrawn draws the roads (the generator's reach over its centre);
- :func:`write_view`: not the roadmap but the recording, seen through a smaller view.
"""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import shapely
from shapely.geometry import Polygon

from intent_core.roadmap import Roadmap, roadmap_filename


def moved(roadmap: Roadmap, shift_m: tuple[float, float]) -> Roadmap:
    """``roadmap`` with every polygon moved by ``shift_m`` (x, y) and the headings kept."""
    roads = [replace(road, polygon=tuple((x + shift_m[0], y + shift_m[1]) for x, y in road.polygon)) for road in roadmap.roads]
    return replace(roadmap, roads=roads)


def arm_of(road_id: str) -> str:
    """The arm a road belongs to by the usual naming, ``<arm>_in`` / ``<arm>_out``."""
    return road_id.rsplit("_", 1)[0]


def one_polygon_per_arm(roadmap: Roadmap) -> Roadmap:
    """``roadmap`` with each arm's roads (:func:`arm_of`) all on the convex hull of their polygons."""
    polygons: dict[str, list[Polygon]] = {}
    for road in roadmap.roads:
        polygons.setdefault(arm_of(road.id), []).append(Polygon(road.polygon))
    hulls = {arm: shapely.union_all(shapes).convex_hull for arm, shapes in polygons.items()}
    roads = [replace(road, polygon=tuple(hulls[arm_of(road.id)].exterior.coords)[:-1]) for road in roadmap.roads]
    return replace(roadmap, roads=roads)


def cut_back(roadmap: Roadmap, centre_m: np.ndarray, radius_m: float) -> Roadmap:
    """``roadmap`` with the part of every polygon within ``radius_m`` of ``centre_m`` (2,) cut
    off, the headings kept (a polygon that would fall apart keeps its largest piece)."""
    box = shapely.Point(float(centre_m[0]), float(centre_m[1])).buffer(radius_m, quad_segs=16)
    roads = []
    for road in roadmap.roads:
        rest = Polygon(road.polygon).difference(box)
        if rest.geom_type == "MultiPolygon":
            rest = max(rest.geoms, key=lambda part: part.area)
        roads.append(replace(road, polygon=tuple(rest.exterior.coords)[:-1]))
    return replace(roadmap, roads=roads)


def write_view(data_dir: Path, out: Path, centres_m: dict[int, np.ndarray], radius_m: float) -> None:
    """The inD recordings ``centres_m`` names (recording id -> (2,) centre, m) of ``data_dir``,
    with only their rows within ``radius_m`` of that centre, as inD files in ``out`` (with their
    meta, background and roadmap): what a smaller view over the junction would have recorded.
    A track whose rows in the view are not one run of frames (it left and came back) is left out."""
    out.mkdir(parents=True, exist_ok=True)
    for recording_id, centre in centres_m.items():
        key = f"{recording_id:02d}"
        tracks = pd.read_csv(data_dir / f"{key}_tracks.csv")
        inside = tracks[np.hypot(tracks["xCenter"] - centre[0], tracks["yCenter"] - centre[1]) <= radius_m]
        spans = inside.groupby("trackId")["frame"].agg(["min", "max", "size"])
        whole = spans.index[spans["max"] - spans["min"] + 1 == spans["size"]]
        meta = pd.read_csv(data_dir / f"{key}_tracksMeta.csv").set_index("trackId").loc[whole].reset_index()
        meta["initialFrame"], meta["finalFrame"] = spans.loc[whole, "min"].to_numpy(), spans.loc[whole, "max"].to_numpy()
        meta["numFrames"] = spans.loc[whole, "size"].to_numpy()
        inside[inside["trackId"].isin(whole)].to_csv(out / f"{key}_tracks.csv", index=False)
        meta.to_csv(out / f"{key}_tracksMeta.csv", index=False)
        recording_meta = pd.read_csv(data_dir / f"{key}_recordingMeta.csv")
        recording_meta.to_csv(out / f"{key}_recordingMeta.csv", index=False)
        if (data_dir / f"{key}_background.png").exists():
            shutil.copy(data_dir / f"{key}_background.png", out / f"{key}_background.png")
        roadmap = roadmap_filename(int(recording_meta["locationId"].iloc[0]))
        if (data_dir / roadmap).exists():
            shutil.copy(data_dir / roadmap, out / roadmap)
