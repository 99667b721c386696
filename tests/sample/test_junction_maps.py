"""Roadmaps from the generated maps of what went wrong on real ones (#27): roundabouts whose ring
links kink, a second junction down an arm, curved arms, turn bays, lane adds and driveways, tracks
cut inside the ring. The truth is the generator's: the routes' maneuvers at the location's junction."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely

from intent_core.labelling import label_recording
from intent_core.labelling.rla import label_roads
from intent_core.maps.from_map import (
    MAX_HEADING_HALF_WIDTH_DEG,
    describe_from_map,
    roadmap_from_map,
    split_lanelets,
    successor_graph,
)
from intent_core.maps.lanelet_map import MapLanelet, load_lanelet_map
from intent_core.maps.lanelet_writer import LaneletDraft, LineDraft, write_lanelet_map
from intent_core.roadmap import Roadmap
from intent_core.sample.junction_maps import (
    PROJECTION,
    RING_RADIUS_M,
    SCENARIOS,
    T_DISTANCE_M,
    ScenarioMap,
    scenario_recording,
    score_labels,
)

AGREEMENT_BAR = 0.98
HALF_LANE = np.array([0.0, 1.75])
UNKNOWN_BAR = 0.10


def _made(name: str, tmp_path: Path, traffic: bool = True) -> tuple[ScenarioMap, Roadmap]:
    scenario = SCENARIOS[name]()
    lanelet_map = load_lanelet_map(scenario.write(tmp_path / f"{name}.osm"), PROJECTION)
    recording, _ = scenario_recording(scenario)
    xy = recording.tracks[["xCenter", "yCenter"]].to_numpy() if traffic else None
    return scenario, roadmap_from_map(lanelet_map, 1, traffic_xy=xy)


def _lanelet_ids(scenario: ScenarioMap, tmp_path: Path) -> dict[str, int]:
    """Each drafted lanelet's id in the written map, matched by its centreline's first point."""
    lanelet_map = load_lanelet_map(tmp_path / f"{scenario.name}.osm", PROJECTION)
    ids = {}
    for key, centre in scenario.centres.items():
        distance = [np.linalg.norm(lanelet.centre_m[[0, -1]] - centre[[0, -1]]) for lanelet in lanelet_map.lanelets]
        ids[key] = lanelet_map.lanelets[int(np.argmin(distance))].id
    return ids


def _road_of(roadmap: Roadmap, lanelet_id: int) -> list[str]:
    return [road.id for road in roadmap.roads if any(entry["id"] == lanelet_id for entry in road.extra["lanelets"])]


@pytest.mark.parametrize("traffic", [True, False], ids=["traffic", "map-only"])
@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_labels_from_the_map_agree_with_the_truth(name: str, traffic: bool, tmp_path: Path) -> None:
    """The bar of every generated map: >= 98% of the decided tracks right, <= 10% of the tracks
    with a true maneuver left unknown, with or without traffic to choose the junction."""
    scenario, roadmap = _made(name, tmp_path, traffic)
    recording, truth = scenario_recording(scenario)
    outcome = score_labels(label_recording(recording, roadmap).labels, truth)
    assert outcome.decided >= 15
    assert outcome.agreement >= AGREEMENT_BAR, outcome
    assert outcome.unknown_share <= UNKNOWN_BAR, outcome


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_one_region_per_arm_and_direction_named_by_bearing(name: str, tmp_path: Path) -> None:
    """Every scenario's arms get the compass names of their bearings: one region each way,
    inbound and outbound told by the traffic's direction, every heading range at most 120 degrees
    wide and centred within 45 degrees of the arm's direction at the junction."""
    scenario, roadmap = _made(name, tmp_path)
    own = [road_id for road_id in roadmap.road_ids if not road_id.startswith("J")]
    assert sorted(own) == sorted(f"{arm}_{way}" for arm in scenario.arms for way in ("in", "out"))
    assert all(road.heading.width_deg <= 2 * MAX_HEADING_HALF_WIDTH_DEG + 1e-6 for road in roadmap.roads)
    for arm, outward_deg in scenario.arms.items():
        assert abs((roadmap.road(f"{arm}_in").heading.mid_deg - (outward_deg + 180.0) + 180.0) % 360.0 - 180.0) < 45.0
        assert abs((roadmap.road(f"{arm}_out").heading.mid_deg - outward_deg + 180.0) % 360.0 - 180.0) < 45.0


@pytest.mark.parametrize("name", ["kinked_ring", "ring_cut_tracks", "ring_and_t", "two_lane_ring"])
def test_circulating_vehicles_are_on_no_region(name: str, tmp_path: Path) -> None:
    """Regions are clipped by the ring and their headings stay narrow: a vehicle anywhere on the
    ring's lane, heading round it, matches no road."""
    _, roadmap = _made(name, tmp_path)
    angles = np.radians(np.arange(0.0, 360.0, 2.0))
    import pandas as pd

    ring = pd.DataFrame(
        {
            "trackId": 1,
            "xCenter": RING_RADIUS_M * np.cos(angles),
            "yCenter": RING_RADIUS_M * np.sin(angles),
            "heading": (np.degrees(angles) + 90.0) % 360.0,
        }
    )
    roads = label_roads(ring, roadmap)
    assert set(roads.road) == {"unknown"}


def test_a_second_junction_ends_the_arm(tmp_path: Path) -> None:
    """The T 85 m east of the ring is a junction of its own: the ring's east regions stop at it,
    its box is in no region, its own arms are regions J2_*, and a vehicle crossing both is labelled
    at the ring (the transitions say the ring's maneuver)."""
    scenario, roadmap = _made("ring_and_t", tmp_path)
    facts = roadmap.extra["fromMap"]["junction"]
    assert facts["kind"] == "roundabout" and facts["junctions"] == 2
    assert facts["others"][0]["name"] == "J2" and facts["others"][0]["regions"] == 4
    assert np.allclose(facts["others"][0]["centre"], [T_DISTANCE_M, 0.0], atol=3.0)
    ids = _lanelet_ids(scenario, tmp_path)
    t_box = [key for key in scenario.centres if key.startswith(("link_to", "TN_to", "TS_to"))]
    assert len(t_box) == 6 and all(not _road_of(roadmap, ids[key]) for key in t_box)
    assert _road_of(roadmap, ids["TN_in0"]) == ["J2_N_in"] and _road_of(roadmap, ids["TS_out0"]) == ["J2_S_out"]
    east = shapely.unary_union([roadmap.road("E_in").shape, roadmap.road("E_out").shape])
    assert east.bounds[2] < T_DISTANCE_M - 5.0, "the east arm's regions end before the T"
    # From the T's north arm round the ring: labelled as from the ring's east arm.
    assert roadmap.maneuver("J2_N_in", "W_out") == roadmap.maneuver("E_in", "W_out") == "straight"
    assert roadmap.maneuver("J2_N_in", "S_out") == "left" and roadmap.maneuver("S_in", "J2_N_out") == "right"
    assert roadmap.maneuver("J2_N_in", "J2_S_out") == "straight", "only the T: its own geometry"
    lines = describe_from_map(roadmap.extra["fromMap"])
    assert lines[0].startswith("Junction: roundabout of 8 lanelets, the one most traffic crosses (") and "1 other junction(s)" in lines[0]
    assert lines[1].startswith("J2: their own arms are regions") and "another junction of the map" in lines[2]
    _, by_map = _made("ring_and_t", tmp_path, traffic=False)
    assert by_map.extra["fromMap"]["junction"]["rule"].startswith("the map's roundabout (of 2 junctions")


def test_curved_arms_read_their_direction_at_the_junction(tmp_path: Path) -> None:
    """The east arm bends 70 degrees over 70 m: its regions' headings are those 10-30 m from the
    junction (east-west), not the arm's mean (35 degrees off)."""
    scenario, roadmap = _made("curved_arms", tmp_path)
    centre = scenario.centres["E_out0"]
    vector = np.diff(centre, axis=0).sum(axis=0)
    mean_deg = np.degrees(np.arctan2(vector[1], vector[0]))
    assert mean_deg >= 30.0, "the arm's mean direction is far from east"
    assert abs(roadmap.road("E_out").heading.mid_deg - 10.0) < 12.0
    assert roadmap.maneuver("S_in", "E_out") == "right" and roadmap.maneuver("W_in", "E_out") == "straight"


def test_turn_bays_lane_adds_and_driveways_stay_part_of_their_arm(tmp_path: Path) -> None:
    """The bay belongs to the south entry, the added lane to the east exit; the driveway is a
    junction of its own (it turns off), and the west exit runs on past it."""
    scenario, roadmap = _made("bays_and_driveway", tmp_path)
    ids = _lanelet_ids(scenario, tmp_path)
    assert _road_of(roadmap, ids["S_bay"]) == ["S_in"] and _road_of(roadmap, ids["S_in0"]) == ["S_in"]
    assert _road_of(roadmap, ids["E_add"]) == ["E_out"]
    assert _road_of(roadmap, ids["W_driveway"]) == []
    assert _road_of(roadmap, ids["W_out1"]) == ["W_out"], "the road past the driveway is still the west exit"
    left_out = roadmap.extra["fromMap"]["leftOut"]
    assert left_out["other_junction"] == 1 and left_out["not_connected"] == 0


def test_the_routing_graph_links_what_the_geometry_cannot(tmp_path: Path) -> None:
    """Two lanelets that share their end nodes but whose centrelines meet at 75 degrees over their
    last 7 m: the geometric join refuses the link, lanelet2's routing graph has it."""
    first = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [21.0, 3.732], [22.0, 7.464]])
    second = np.array([[22.0, 7.464], [32.0, 7.464], [42.0, 7.464]])
    lines = [
        LineDraft("a_l", first + HALF_LANE),
        LineDraft("a_r", first - HALF_LANE),
        LineDraft("b_l", second + HALF_LANE),
        LineDraft("b_r", second - HALF_LANE),
    ]
    drafts = [LaneletDraft("a_l", "a_r", {"subtype": "road"}), LaneletDraft("b_l", "b_r", {"subtype": "road"})]
    write_lanelet_map(tmp_path / "shared.osm", lines, drafts, PROJECTION, share_points=True)
    write_lanelet_map(tmp_path / "apart.osm", lines, drafts, PROJECTION)
    shared, apart = load_lanelet_map(tmp_path / "shared.osm", PROJECTION), load_lanelet_map(tmp_path / "apart.osm", PROJECTION)
    lanelets = shared.vehicle_lanelets
    assert successor_graph(lanelets) == [[], []], "75 degrees is past the geometric join"
    assert successor_graph(lanelets, shared.routed_successors) == [[1], []]
    assert apart.routed_successors == {lanelet.id: () for lanelet in apart.lanelets}, "no shared nodes, no routing link"


def test_split_lanelets_cuts_long_lanelets_into_linked_pieces() -> None:
    centre = np.array([[0.0, 0.0], [25.0, 0.0]])
    long = MapLanelet(7, centre + HALF_LANE, centre - HALF_LANE, centre, 70, 71, {"subtype": "road"})
    short_centre = np.array([[25.0, 0.0], [30.0, 0.0]])
    short = MapLanelet(8, short_centre + HALF_LANE, short_centre - HALF_LANE, short_centre, 80, 81)
    pieces, successors, owner = split_lanelets((long, short), [[1], []])
    assert owner == [0, 0, 0, 1]
    np.testing.assert_allclose([piece.length_m for piece in pieces], [25 / 3, 25 / 3, 25 / 3, 5.0])
    assert successors == [[1], [2], [3], []]
    assert all(piece.id == 7 and piece.tags == {"subtype": "road"} for piece in pieces[:3])
    np.testing.assert_allclose(pieces[1].left_m[[0, -1]], [[25 / 3, 1.75], [50 / 3, 1.75]])
    assert pieces[0].centre_m[-1].tolist() == pieces[1].centre_m[0].tolist()
