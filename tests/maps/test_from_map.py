"""Roadmaps from lanelet2 maps: the bars (agreement with the shipped roadmaps), roundabouts, errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from intent_core.data import find_recordings, get_adapter, load_recording, load_source
from intent_core.data.map_roadmap import roadmap_for_location
from intent_core.labelling import label_recording
from intent_core.maps.from_map import compass_name, junction_lanelets, roadmap_from_map, successor_graph
from intent_core.maps.lanelet_map import MapError, MapLanelet, MapProjection, load_lanelet_map
from intent_core.maps.lanelet_writer import LaneletDraft, LineDraft, write_lanelet_map
from intent_core.roadmap import Roadmap
from intent_core.sample import load_truth
from intent_core.sample.formats import load_interaction_truth
from intent_core.workspace import REPO_ROOT, Workspace

AGREEMENT_BAR = 0.98


def _crossing_vehicles(map_labels: pd.DataFrame, hand_labels: pd.DataFrame, truth: pd.DataFrame) -> pd.DataFrame:
    """Moving vehicles that cross the junction (the generator's truth), with both roadmaps' maneuvers."""
    merged = map_labels.merge(hand_labels, on="trackId", suffixes=("_map", "_hand")).merge(truth, on="trackId")
    return merged[(merged["excluded_map"] == "") & (merged["parked"] == 0) & (merged["crossesJunction"] == 1)]


def test_sample_roadmaps_from_the_map_agree_with_the_shipped_ones(sample_dir: Path) -> None:
    """The bar: on every bundled recording, >= 98% of the moving vehicles that cross the junction get
    the shipped roadmap's maneuver, and at least as many the true one."""
    crossing = []
    for source in find_recordings(sample_dir):
        recording = load_recording(sample_dir, source.recording_id)
        from_map, map_path = roadmap_for_location(sample_dir, recording.location_id)
        assert map_path.name == f"location{recording.location_id}.osm"
        hand = Roadmap.load(sample_dir / f"location_{recording.location_id}.roadmap.json")
        rows = _crossing_vehicles(
            label_recording(recording, from_map).labels,
            label_recording(recording, hand).labels,
            load_truth(sample_dir, source.recording_id),
        )
        crossing.append(rows)
    rows = pd.concat(crossing)
    assert len(rows) > 200
    agreement = float((rows["maneuver_map"] == rows["maneuver_hand"]).mean())
    assert agreement >= AGREEMENT_BAR, f"{agreement:.3f} of {len(rows)} vehicles"
    assert (rows["maneuver_map"] == rows["maneuver"]).mean() >= (rows["maneuver_hand"] == rows["maneuver"]).mean()


def test_interaction_roadmaps_from_the_map_agree_with_the_generators(interaction_dir: Path) -> None:
    """The same bar on the INTERACTION-format fixture (its map has lat/lon near 0, frame offset by 1000 m)."""
    adapter = get_adapter("interaction")
    crossing = []
    for source in find_recordings(interaction_dir, "interaction"):
        recording = load_source(source, Workspace(interaction_dir / "ws"))
        from_map = roadmap_from_map(adapter.load_map(interaction_dir, recording.location_id), recording.location_id)
        hand = Roadmap.load(interaction_dir / f"location_{recording.location_id}.roadmap.json")
        crossing.append(
            _crossing_vehicles(
                label_recording(recording, from_map).labels,
                label_recording(recording, hand).labels,
                load_interaction_truth(interaction_dir, source.key),
            )
        )
    rows = pd.concat(crossing)
    assert len(rows) > 60
    assert (rows["maneuver_map"] == rows["maneuver_hand"]).mean() >= AGREEMENT_BAR


def test_regions_are_one_per_arm_and_direction_and_leave_the_junction_out(sample_dir: Path) -> None:
    roadmap, _ = roadmap_for_location(sample_dir, 101)
    assert roadmap.road_ids == ["E_in", "E_out", "N_in", "N_out", "W_in", "W_out", "SE_in", "SE_out"]
    # Arms at 21, 112, 201 and 293 degrees: an entry's traffic heads the opposite way, +-30 degrees
    # past its lanes (straight ones), so each range is 60 degrees wide around that direction.
    for road_id, arm_deg in (("E", 21.0), ("N", 112.0), ("W", 201.0), ("SE", 293.0)):
        entry, exit_ = roadmap.road(f"{road_id}_in").heading, roadmap.road(f"{road_id}_out").heading
        assert entry.mid_deg == pytest.approx((arm_deg + 180) % 360, abs=0.01) and entry.width_deg == pytest.approx(60.0, abs=0.01)
        assert exit_.mid_deg == pytest.approx(arm_deg, abs=0.01)
    centre = np.array(roadmap.extra["fromMap"]["junctionCentre"])
    assert all(not road.shape.contains(__import__("shapely").Point(centre)) for road in roadmap.roads), "the junction box is left out"
    assert roadmap.maneuver("SE_in", "N_out") == "straight" and roadmap.maneuver("SE_in", "E_out") == "right"
    assert roadmap.maneuver("SE_in", "W_out") == "left"


def test_unknown_tags_of_the_lanelets_survive_into_the_roadmap(sample_dir: Path, tmp_path: Path) -> None:
    roadmap, _ = roadmap_for_location(sample_dir, 102)
    path = tmp_path / "r.json"
    roadmap.save(path)
    road = json.loads(path.read_text())["roads"][0]
    assert {lanelet["tags"]["intent:arm"] for lanelet in road["lanelets"]} <= {"A", "B", "C"}
    assert all(lanelet["tags"]["subtype"] == "road" for lanelet in road["lanelets"])
    again = Roadmap.load(path)
    assert again.roads[0].extra["lanelets"] == road["lanelets"], "the Roads page rewrites the file with them"


def test_compass_names() -> None:
    assert [compass_name(a) for a in (0, 22.4, 22.6, 90, 180, 200, 270, 292.4, 292.6, 359)] == [
        "E",
        "E",
        "NE",
        "N",
        "W",
        "W",
        "S",
        "S",
        "SE",
        "E",
    ]


def _ring_points(radius_m: float, start_deg: float, end_deg: float) -> np.ndarray:
    angles = np.radians(np.linspace(start_deg, end_deg, max(3, int(abs(end_deg - start_deg) / 5) + 1)))
    return np.stack([radius_m * np.cos(angles), radius_m * np.sin(angles)], axis=1)


def _offset(centre: np.ndarray, half_width_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Left and right bounds of a centreline (N, 2)."""
    tangent = np.gradient(centre, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    return centre + half_width_m * normal, centre - half_width_m * normal


def _bezier(p0: np.ndarray, d0: np.ndarray, p3: np.ndarray, d3: np.ndarray, reach: float) -> np.ndarray:
    t = np.linspace(0, 1, 12)[:, None]
    p1, p2 = p0 + reach * d0, p3 - reach * d3
    return (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t**2 * p2 + t**3 * p3


def write_roundabout(path: Path) -> None:
    """A one-lane roundabout (ring radius 14 m, counter-clockwise) with arms E, N, W, S; entries
    bend into the ring 25 degrees after their arm, exits leave it 25 degrees before theirs."""
    radius, half, bend = 14.0, 2.0, 25.0
    arms = (0.0, 90.0, 180.0, 270.0)
    nodes = sorted([(a - bend) % 360 for a in arms] + [(a + bend) % 360 for a in arms])
    lines, lanelets = [], []
    for index, start in enumerate(nodes):
        end = nodes[(index + 1) % len(nodes)]
        end = end + 360 if end <= start else end
        left, right = _offset(_ring_points(radius, start, end), half)
        lines += [LineDraft(f"ring{index}_l", left, {"type": "virtual"}), LineDraft(f"ring{index}_r", right, {"type": "curbstone"})]
        lanelets.append(LaneletDraft(f"ring{index}_l", f"ring{index}_r", {"subtype": "road"}))
    for arm in arms:
        u = np.array([math.cos(math.radians(arm)), math.sin(math.radians(arm))])
        n = np.array([-u[1], u[0]])
        for inbound in (True, False):
            node_deg = arm + bend if inbound else arm - bend
            node = radius * np.array([math.cos(math.radians(node_deg)), math.sin(math.radians(node_deg))])
            tangent = np.array([-math.sin(math.radians(node_deg)), math.cos(math.radians(node_deg))])
            side = n * 2.5 * (1 if inbound else -1)
            near, far = 24.0 * u + side, 60.0 * u + side
            straight = np.linspace(far, near, 10) if inbound else np.linspace(near, far, 10)
            curve = _bezier(near, -u, node, tangent, 5.0) if inbound else _bezier(node, tangent, near, u, 5.0)
            centre = np.concatenate([straight, curve[1:]]) if inbound else np.concatenate([curve, straight[1:]])
            left, right = _offset(centre, half)
            key = f"arm{arm:.0f}_{'in' if inbound else 'out'}"
            lines += [LineDraft(f"{key}_l", left, {"type": "line_thin"}), LineDraft(f"{key}_r", right, {"type": "curbstone"})]
            lanelets.append(LaneletDraft(f"{key}_l", f"{key}_r", {"subtype": "road"}))
    write_lanelet_map(path, lines, lanelets, MapProjection(0.0, 0.0))


def test_a_roundabouts_ring_is_the_junction_and_exits_read_by_the_heading_rule(tmp_path: Path) -> None:
    """rounD's maneuvers follow the contract: from the south, the first exit (east) is right, the
    second (north) straight, the third (west) left, all the way round a u_turn."""
    path = tmp_path / "roundabout.osm"
    write_roundabout(path)
    lanelet_map = load_lanelet_map(path, MapProjection(0.0, 0.0))
    roadmap = roadmap_from_map(lanelet_map, 0)
    assert sorted(roadmap.road_ids) == sorted(f"{d}_{w}" for d in ("E", "N", "W", "S") for w in ("in", "out"))
    ring_ids = {lanelet.id for lanelet in lanelet_map.lanelets if np.linalg.norm(lanelet.centre_m, axis=1).max() < 15}
    used = {entry["id"] for road in roadmap.roads for entry in road.extra["lanelets"]}
    assert len(ring_ids) == 8 and not ring_ids & used
    assert [roadmap.maneuver("S_in", f"{d}_out") for d in ("E", "N", "W", "S")] == ["right", "straight", "left", "u_turn"]
    assert [roadmap.maneuver("E_in", f"{d}_out") for d in ("N", "W", "S")] == ["right", "straight", "left"]


def test_bad_maps_get_one_sentence(tmp_path: Path) -> None:
    cases = {
        "missing.osm": None,
        "text.osm": "not a map at all",
        "html.osm": "<html><body/></html>",
        "empty.osm": '<?xml version="1.0"?><osm version="0.6"><node id="1" lat="0" lon="0"/></osm>',
        "nobound.osm": '<?xml version="1.0"?><osm version="0.6"><relation id="5"><member type="way" ref="9" role="right"/>'
        '<tag k="type" v="lanelet"/></relation><way id="9"/></osm>',
        "dangling.osm": '<?xml version="1.0"?><osm version="0.6"><relation id="5"><member type="way" ref="8" role="left"/>'
        '<member type="way" ref="9" role="right"/><tag k="type" v="lanelet"/></relation><way id="9"/></osm>',
        # Billion laughs: ten entities of ten of the one before (#32: it was "not an XML file").
        "laughs.osm": '<?xml version="1.0"?><!DOCTYPE osm [<!ENTITY l0 "lol">'
        + "".join(f'<!ENTITY l{i} "{f"&l{i - 1};" * 10}">' for i in range(1, 10))
        + "]><osm>&l9;</osm>",
    }
    expected = {
        "missing.osm": "missing.osm does not exist (expected a lanelet2 OSM file).",
        "text.osm": "text.osm: not an XML file (line 1, column 0; expected a lanelet2 OSM map).",
        "html.osm": "html.osm: the XML's root element is <html> (expected <osm>, a lanelet2 map).",
        "empty.osm": "empty.osm: no lanelets (expected relations tagged type=lanelet).",
        "nobound.osm": "nobound.osm: lanelet 5 has 0 'left' bound(s) (expected exactly one way with role left).",
        "dangling.osm": "dangling.osm: lanelet 5's left bound, way 8, is not in the file.",
        "laughs.osm": "laughs.osm: refused, its XML entities expand without bound (line 1, column 556; a lanelet2 map declares no entities).",
    }
    for name, text in cases.items():
        if text is not None:
            (tmp_path / name).write_text(text)
        with pytest.raises(MapError) as caught:
            load_lanelet_map(tmp_path / name, MapProjection())
        assert str(caught.value).endswith(expected[name]), name


def test_a_map_without_a_junction_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "road.osm"
    left, right = np.array([[0.0, 2.0], [50.0, 2.0]]), np.array([[0.0, -2.0], [50.0, -2.0]])
    write_lanelet_map(path, [LineDraft("l", left), LineDraft("r", right)], [LaneletDraft("l", "r", {"subtype": "road"})], MapProjection())
    with pytest.raises(MapError, match=r"road.osm: no junction found \(no lanelets merge, diverge or cross"):
        roadmap_from_map(load_lanelet_map(path, MapProjection()), 1)


def test_the_written_map_reads_back_to_the_same_metres(tmp_path: Path) -> None:
    """Write (local + UTM origin -> lat/lon) and read (lat/lon -> UTM - origin) are inverse to 1 mm."""
    projection = MapProjection(50.78, 6.06, offset_origin=False, x_origin_m=294101.0, y_origin_m=5628101.0)
    points = np.array([[0.0, 0.0], [130.0, -88.0], [65.5, -40.25]])
    write_lanelet_map(
        tmp_path / "m.osm", [LineDraft("l", points), LineDraft("r", points + np.array([0.0, -3.5]))], [LaneletDraft("l", "r")], projection
    )
    lanelet_map = load_lanelet_map(tmp_path / "m.osm", projection)
    np.testing.assert_allclose(lanelet_map.lanelets[0].left_m, points, atol=1e-3)
    text = (tmp_path / "m.osm").read_text()
    # 294101 m east in UTM zone 32 lies west of its 9 degree meridian, at about 50.8 N.
    lats = [float(part.split('"')[1]) for part in text.split("lat=")[1:]]
    lons = [float(part.split('"')[1]) for part in text.split("lon=")[1:]]
    assert all(50.7 < lat < 50.85 for lat in lats) and all(6.0 < lon < 6.2 for lon in lons)


def test_cli_roadmap_from_map_writes_refuses_to_overwrite_and_names_a_missing_map(sample_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "from_map.json"
    command = [sys.executable, "-m", "intent_core", "roadmap-from-map", "--data", str(sample_dir), "--location", "102", "--out", str(out)]
    done = subprocess.run(command, capture_output=True, text=True, cwd=REPO_ROOT, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("location 102: 6 regions from location102.osm (NE_in, NE_out, NW_in, NW_out, SE_in, SE_out)")
    assert Roadmap.load(out).location_id == 102
    again = subprocess.run(command, capture_output=True, text=True, cwd=REPO_ROOT, check=False)
    assert (
        again.returncode == 1
        and again.stderr.strip() == f"error: {out} exists: pass --force to replace it (a roadmap someone edited would be lost)."
    )
    missing = subprocess.run(
        [*command[:-4], "--location", "7", "--out", str(tmp_path / "x.json")], capture_output=True, text=True, cwd=REPO_ROOT, check=False
    )
    assert missing.returncode == 1
    assert (
        missing.stderr.strip()
        == f"error: No recording of location 7 in {sample_dir}: inD maps are placed with a recording's xUtmOrigin/yUtmOrigin."
    )


def test_levelx_maps_are_found_beside_the_data_folder_or_named(sample_dir: Path, tmp_path: Path) -> None:
    """A download's ``data/`` and ``maps/`` are siblings; two candidates are an error naming both."""
    import shutil

    release = tmp_path / "inD-dataset-v1.1"
    data = release / "data"
    data.mkdir(parents=True)
    for path in sample_dir.glob("0[14]_*"):
        shutil.copy(path, data / path.name)
    shutil.copytree(sample_dir / "maps", release / "maps")
    adapter = get_adapter("ind")
    assert adapter.map_path(data, 101).relative_to(release).as_posix() == "maps/lanelets/101_sample_crossing_4_arms/location101.osm"
    shutil.copy(adapter.map_path(data, 101), release / "maps" / "101_copy.osm")
    with pytest.raises(MapError, match=r"^Several maps for location 101: 101_copy.osm, location101.osm \(pass the one to use\)\.$"):
        adapter.map_path(data, 101)
    roadmap, used = roadmap_for_location(data, 101, map_file=release / "maps" / "101_copy.osm")
    assert used.name == "101_copy.osm" and len(roadmap.roads) == 8
    with pytest.raises(MapError, match=r"^No lanelet2 map for location 102 in "):
        shutil.rmtree(release / "maps" / "lanelets" / "102_sample_t-junction")
        adapter.map_path(data, 102)
    toy = get_adapter("interaction")
    with pytest.raises(MapError, match=r"^No INTERACTION location 5 in "):
        toy.load_map(tmp_path, 5)


def test_a_map_of_crosswalks_only_has_no_road_to_start_from(tmp_path: Path) -> None:
    path = tmp_path / "walks.osm"
    left, right = np.array([[0.0, 2.0], [50.0, 2.0]]), np.array([[0.0, -2.0], [50.0, -2.0]])
    write_lanelet_map(
        path, [LineDraft("l", left), LineDraft("r", right)], [LaneletDraft("l", "r", {"subtype": "crosswalk"})], MapProjection()
    )
    with pytest.raises(MapError, match=r"^walks.osm: no lanelet for vehicles \(every lanelet is a crosswalk, walkway or the like\)\.$"):
        roadmap_from_map(load_lanelet_map(path, MapProjection()), 1)


def _fork_map(path: Path, merge: bool) -> None:
    """One road forking into two at 20 degrees either side (``merge``: driven the other way, two
    roads merging into one): nothing crosses, so only the fork (or the merge) marks the junction."""
    pieces = {
        "stem": np.array([[-50.0, 0.0], [0.0, 0.0]]),
        "branch_up": np.array([[0.0, 0.0], [20.0, 7.28]]),
        "branch_down": np.array([[0.0, 0.0], [20.0, -7.28]]),
        "arm_up": np.array([[20.0, 7.28], [60.0, 21.84]]),
        "arm_down": np.array([[20.0, -7.28], [60.0, -21.84]]),
    }
    lines, lanelets = [], []
    for name, centre in pieces.items():
        centre = np.linspace(centre[0], centre[1], 6)
        left, right = _offset(centre[::-1] if merge else centre, 1.75)
        lines += [LineDraft(f"{name}_l", left), LineDraft(f"{name}_r", right)]
        lanelets.append(LaneletDraft(f"{name}_l", f"{name}_r", {"subtype": "road", "name": name}))
    write_lanelet_map(path, lines, lanelets, MapProjection())


@pytest.mark.parametrize("merge", [False, True])
def test_a_fork_or_a_merge_alone_marks_the_junction(tmp_path: Path, merge: bool) -> None:
    path = tmp_path / "fork.osm"
    _fork_map(path, merge)
    lanelet_map = load_lanelet_map(path, MapProjection())
    roadmap = roadmap_from_map(lanelet_map, 1)
    names = {road.id: sorted(entry["tags"]["name"] for entry in road.extra["lanelets"]) for road in roadmap.roads}
    # Names are the arms' bearings from the junction's centre: the branches' arms lie about 25
    # degrees either side of east, 10-30 m out, so north-east and south-east. A branch is junction
    # only while it turns (its first 10 m piece here, as it runs straight on from the fork): the rest
    # of it belongs to its arm.
    assert names["NE_in" if merge else "NE_out"] == ["arm_up", "branch_up"]
    assert names["SE_in" if merge else "SE_out"] == ["arm_down", "branch_down"]
    assert names["W_out" if merge else "W_in"] == ["stem"] and len(names) == 3
    facts = roadmap.extra["fromMap"]
    assert facts["junction"]["lanelets"] == 2 and facts["leftOut"]["junction"] == 0, "no branch lies wholly in the junction"


def _lanelet(number: int, centre: list[list[float]]) -> MapLanelet:
    points = np.array(centre, dtype=float)
    left, right = _offset(np.linspace(points[0], points[-1], 5), 1.75)
    return MapLanelet(id=number, left_m=left, right_m=right, centre_m=points, left_id=10 * number, right_id=10 * number + 1)


@pytest.mark.parametrize("merge", [False, True])
def test_branches_that_only_touch_are_the_junction(merge: bool) -> None:
    """Centrelines that meet exactly at a fork (or a merge) touch without crossing: the fork itself
    marks its branches as the junction."""
    centres = [[[-50, 0], [0, 0]], [[0, 0], [20, 7.28]], [[0, 0], [20, -7.28]], [[20, 7.28], [60, 21.84]], [[20, -7.28], [60, -21.84]]]
    lanelets = tuple(_lanelet(i, c[::-1] if merge else c) for i, c in enumerate(centres))
    successors = successor_graph(lanelets)
    assert successors == ([[], [0], [0], [1], [2]] if merge else [[1, 2], [3], [4], [], []])
    assert junction_lanelets(lanelets, successors) == {1, 2}
