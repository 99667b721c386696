"""The roadmap contract: parsing errors, maneuver geometry, overrides, round trips, atomic save."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from intent_core.errors import RoadmapError
from intent_core.roadmap import HeadingRange, Roadmap, maneuver_from_turn, roadmap_filename, wrap_deg_signed

SQUARE = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]


def _roadmap_dict() -> dict:
    return {
        "format": "intent-roadmap/1",
        "locationId": 7,
        "drawnBy": "tester",
        "roads": [
            {"id": "S_in", "polygon": SQUARE, "heading": [45, 135], "color": "#ff0000"},
            {"id": "E_out", "polygon": SQUARE, "heading": [342, 52]},
            {"id": "W_out", "polygon": SQUARE, "heading": [150, 210]},
            {"id": "N_out", "polygon": SQUARE, "heading": [60, 120]},
        ],
        "transitions": [{"from": "S_in", "to": "W_out", "maneuver": "left", "reason": "legal"}],
    }


def test_heading_range_wraps_through_zero() -> None:
    heading = HeadingRange(342.0, 52.0)
    assert heading.width_deg == pytest.approx(70.0)
    assert heading.mid_deg == pytest.approx(17.0)
    inside = heading.contains(np.array([342.0, 350.0, 0.0, 359.99, 52.0, 360.0, -5.0, 53.0, 341.0, 180.0]))
    assert inside.tolist() == [True, True, True, True, True, True, True, False, False, False]
    assert HeadingRange(0.0, 360.0).contains(np.array([0.0, 123.0, 359.0])).all()
    assert HeadingRange(10.0, 20.0).contains(np.array([9.9, 10.0, 20.0, 20.1])).tolist() == [False, True, True, False]


@pytest.mark.parametrize(
    ("turn_deg", "maneuver"),
    [
        (0, "straight"),
        (45, "straight"),
        (-45, "straight"),
        (45.1, "left"),
        (134.9, "left"),
        (135, "u_turn"),
        (-134.9, "right"),
        (-45.1, "right"),
        (-135, "u_turn"),
        (180, "u_turn"),
    ],
)
def test_maneuver_thresholds(turn_deg: float, maneuver: str) -> None:
    assert maneuver_from_turn(turn_deg) == maneuver


def test_wrap_is_half_open() -> None:
    np.testing.assert_allclose(wrap_deg_signed(np.array([180.0, -180.0, 190.0, -190.0, 360.0])), [180, 180, -170, 170, 0])


def test_maneuver_table_uses_geometry_and_overrides() -> None:
    roadmap = Roadmap.from_dict(_roadmap_dict())
    # S_in mid 90 -> E_out mid 17: -73 right; -> N_out mid 90: straight; -> W_out mid 180: +90 left (also overridden)
    assert roadmap.geometric_maneuver("S_in", "E_out") == "right"
    assert roadmap.maneuver("S_in", "N_out") == "straight"
    assert roadmap.maneuver("S_in", "W_out") == "left"
    assert roadmap.maneuver("E_out", "W_out") == "u_turn"  # 17 -> 180: 163 degrees
    assert roadmap.maneuver("S_in", "S_in") == "unknown"
    table = roadmap.maneuver_table()
    assert table.shape == (4, 4)
    assert table.loc["S_in", "E_out"] == "right"

    overridden = _roadmap_dict()
    overridden["transitions"] = [{"from": "S_in", "to": "N_out", "maneuver": "left"}]
    assert Roadmap.from_dict(overridden).maneuver_table().loc["S_in", "N_out"] == "left"


def test_round_trip_keeps_unknown_keys(tmp_path: Path) -> None:
    data = _roadmap_dict()
    path = tmp_path / "map.json"
    Roadmap.from_dict(copy.deepcopy(data)).save(path)
    reloaded = json.loads(path.read_text())
    assert reloaded["drawnBy"] == "tester"
    assert reloaded["roads"][0]["color"] == "#ff0000"
    assert reloaded["transitions"][0]["reason"] == "legal"
    assert Roadmap.load(path).to_dict() == reloaded
    assert [p.name for p in tmp_path.iterdir()] == ["map.json"], "no temporary file left behind"


def _broken(mutate) -> dict:
    data = _roadmap_dict()
    mutate(data)
    return data


BROKEN = {
    "too few points": (lambda d: d["roads"][1].update(polygon=[[0, 0], [1, 1]]), ["'E_out'", "2 points", "at least 3"]),
    "non-finite coordinate": (lambda d: d["roads"][0].update(polygon=[[0, 0], [float("nan"), 1], [1, 0]]), ["'S_in'", "non-finite"]),
    "text coordinate": (lambda d: d["roads"][0].update(polygon=[[0, 0], ["a", 1], [1, 0]]), ["'S_in'", "non-finite or non-numeric"]),
    "heading above 360": (lambda d: d["roads"][2].update(heading=[10, 400]), ["'W_out'", "400", "[0, 360]"]),
    "negative heading": (lambda d: d["roads"][2].update(heading=[-10, 40]), ["'W_out'", "-10", "[0, 360]"]),
    "heading not a pair": (lambda d: d["roads"][2].update(heading=[10]), ["'W_out'", "[lo, hi]"]),
    "duplicate id": (lambda d: d["roads"][3].update(id="S_in"), ["'S_in'", "twice"]),
    "unknown format": (lambda d: d.update(format="intent-roadmap/9"), ["unknown format 'intent-roadmap/9'"]),
    "unknown road in transition": (
        lambda d: d["transitions"].append({"from": "S_in", "to": "X", "maneuver": "left"}),
        ["unknown road 'X'"],
    ),
    "unknown maneuver": (lambda d: d["transitions"][0].update(maneuver="sideways"), ["unknown maneuver 'sideways'"]),
    "self-crossing polygon": (lambda d: d["roads"][0].update(polygon=[[0, 0], [10, 10], [10, 0], [0, 10]]), ["'S_in'", "crosses itself"]),
    "zero area": (lambda d: d["roads"][0].update(polygon=[[0, 0], [1, 1], [2, 2]]), ["'S_in'", "zero area"]),
    "reserved id": (lambda d: d["roads"][0].update(id="a|b"), ["'a|b'", "may not"]),
    "too many vertices": (
        lambda d: d["roads"][0].update(polygon=[[math.cos(a / 400), math.sin(a / 400)] for a in range(2513)]),
        ["'S_in'", "2513 points", "at most 2000"],
    ),
    "too many roads": (lambda d: d.update(roads=[{**d["roads"][0], "id": f"r{i}"} for i in range(501)]), ["501 roads", "at most 500"]),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_broken_roadmaps_name_the_problem(case: str) -> None:
    mutate, parts = BROKEN[case]
    with pytest.raises(RoadmapError) as caught:
        Roadmap.from_dict(_broken(mutate), source="map.json")
    message = str(caught.value)
    assert message.startswith("map.json")
    for part in parts:
        assert part in message, f"{part!r} not in {message!r}"


def test_load_reports_bad_json_and_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    path.write_text('{"format": "intent-roadmap/1", ')
    with pytest.raises(RoadmapError, match=r"bad.json: not valid JSON \(line 1"):
        Roadmap.load(path)
    with pytest.raises(RoadmapError, match="does not exist"):
        Roadmap.load(tmp_path / "absent.json")


def test_shipped_roadmaps_cover_every_arm(sample_dir: Path) -> None:
    for location_id, arms in ((101, "NWSE"), (102, "ABC")):
        roadmap = Roadmap.load(sample_dir / roadmap_filename(location_id))
        assert roadmap.location_id == location_id
        assert sorted(roadmap.road_ids) == sorted(f"{arm}_{side}" for arm in arms for side in ("in", "out"))


def test_huge_and_deep_files_are_refused_quickly_with_one_sentence(tmp_path: Path) -> None:
    """A 20,000-vertex polygon once cost a MemoryError and a 10,000-vertex one 19 s: now each is
    one sentence, decided by a count before any geometry is built."""
    data = _roadmap_dict()
    data["roads"][0]["polygon"] = [[math.cos(a / 3000), math.sin(a / 3000)] for a in range(20_000)]
    with pytest.raises(RoadmapError, match="20000 points \\(at most 2000\\)"):
        Roadmap.loads(json.dumps(data), source="big.json")
    with pytest.raises(RoadmapError, match=r"deep\.json: JSON nested too deeply"):
        Roadmap.loads("[" * 50_000 + "]" * 50_000, source="deep.json")
    with pytest.raises(RoadmapError, match="nested too deeply"):
        nested: list = [1]
        for _ in range(40):
            nested = [nested]
        Roadmap.loads(json.dumps({**_roadmap_dict(), "extra": nested}))
    large = tmp_path / "large.json"
    large.write_text(" " * (5 * 1024 * 1024 + 1))
    with pytest.raises(RoadmapError, match=r"large\.json: the file has 5,242,881 bytes"):
        Roadmap.load(large)
    # The largest allowed polygon still validates, fast.
    data["roads"][0]["polygon"] = [[math.cos(a / 318.3), math.sin(a / 318.3)] for a in range(2000)]
    assert len(Roadmap.loads(json.dumps(data)).roads[0].polygon) == 2000


def test_a_road_without_an_id_is_one_sentence_naming_the_road() -> None:
    from intent_core.errors import RoadmapError

    data = {"format": "intent-roadmap/1", "locationId": 1, "roads": [{"id": "", "polygon": [[0, 0], [1, 0], [0, 1]], "heading": [0, 90]}]}
    with pytest.raises(RoadmapError) as error:
        Roadmap.from_dict(data, source="mine.json")
    assert str(error.value) == "mine.json: road #1 needs a non-empty string 'id', found ''."


def test_a_roadmap_may_hold_exactly_the_most_roads_and_not_one_more() -> None:
    from intent_core.errors import RoadmapError
    from intent_core.roadmap import MAX_ROADS

    def roads(count: int) -> list[dict]:
        return [{"id": f"r{i}", "polygon": [[i, 0], [i + 1, 0], [i, 1]], "heading": [0, 90]} for i in range(count)]

    assert len(Roadmap.from_dict({"format": "intent-roadmap/1", "locationId": 1, "roads": roads(MAX_ROADS)}).roads) == MAX_ROADS
    with pytest.raises(RoadmapError) as error:
        Roadmap.from_dict({"format": "intent-roadmap/1", "locationId": 1, "roads": roads(MAX_ROADS + 1)})
    assert f"{MAX_ROADS + 1} roads (a roadmap may have at most {MAX_ROADS})." in str(error.value)


def test_a_roadmap_built_in_code_is_held_to_the_same_road_limit() -> None:
    from intent_core.roadmap import MAX_ROADS, Road

    roads = [Road(f"r{i}", ((i, 0.0), (i + 1, 0.0), (i, 1.0)), HeadingRange(0.0, 90.0)) for i in range(MAX_ROADS + 1)]
    with pytest.raises(RoadmapError) as error:
        Roadmap(location_id=1, roads=roads)
    assert str(error.value) == f"{MAX_ROADS + 1} roads (a roadmap may have at most {MAX_ROADS})."


def test_a_broken_transition_is_named_by_its_number_and_what_was_found() -> None:
    base = {"format": "intent-roadmap/1", "locationId": 1, "roads": [{"id": "a", "polygon": [[0, 0], [1, 0], [0, 1]], "heading": [0, 90]}]}
    good = {"from": "a", "to": "a", "maneuver": "u_turn"}
    with pytest.raises(RoadmapError) as not_object:
        Roadmap.from_dict({**base, "transitions": [good, 7]}, source="map.json")
    assert str(not_object.value) == "map.json: transition #2 must be an object, found int."
    with pytest.raises(RoadmapError) as not_string:
        Roadmap.from_dict({**base, "transitions": [{**good, "to": 5}]}, source="map.json")
    assert str(not_string.value) == "map.json: transition #1 needs a string 'to', found 5."


def test_a_transition_with_an_unknown_maneuver_names_the_ones_allowed() -> None:
    base = {"format": "intent-roadmap/1", "locationId": 1, "roads": [{"id": "a", "polygon": [[0, 0], [1, 0], [0, 1]], "heading": [0, 90]}]}
    with pytest.raises(RoadmapError) as error:
        Roadmap.from_dict({**base, "transitions": [{"from": "a", "to": "a", "maneuver": "sideways"}]})
    assert str(error.value).endswith(
        "transition 'a' -> 'a': unknown maneuver 'sideways' (expected one of straight, left, right, u_turn, unknown)."
    )


def test_the_workspace_roadmap_of_a_location_wins_over_the_data_folders(tmp_path: Path) -> None:
    from intent_core.roadmap import find_roadmap_path
    from intent_core.workspace import Workspace

    data, workspace = tmp_path / "data", Workspace.resolve(tmp_path / "ws")
    data.mkdir()
    assert find_roadmap_path(101, data, workspace) is None
    (data / "location_101.roadmap.json").write_text("{}")
    assert find_roadmap_path(101, data, workspace) == data / "location_101.roadmap.json"
    workspace.roadmaps_dir.mkdir(parents=True, exist_ok=True)
    (workspace.roadmaps_dir / "location_101.roadmap.json").write_text("{}")  # where earlier versions saved inD's
    assert find_roadmap_path(101, data, workspace) == workspace.roadmaps_dir / "location_101.roadmap.json"
    assert find_roadmap_path(101, data, workspace, "interaction") == data / "location_101.roadmap.json", "not another dataset's"
    (workspace.roadmaps_dir / "ind").mkdir()
    (workspace.roadmaps_dir / "ind" / "location_101.roadmap.json").write_text("{}")
    assert find_roadmap_path(101, data, workspace) == workspace.roadmaps_dir / "ind" / "location_101.roadmap.json"
    assert find_roadmap_path(102, data, workspace) is None


def test_an_ind_roadmap_where_an_earlier_version_saved_it_moves_on_the_first_save(tmp_path: Path) -> None:
    from intent_core.roadmap import find_roadmap_path, save_workspace_roadmap
    from intent_core.workspace import Workspace

    workspace = Workspace(tmp_path / "ws")
    square = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]
    old = Roadmap.empty(101).with_road("A_in", square, HeadingRange(0, 10))
    legacy = workspace.roadmaps_dir / roadmap_filename(101)
    legacy.parent.mkdir(parents=True)
    old.save(legacy)
    edited = old.with_road("B_out", square, HeadingRange(80, 100))
    path, backup = save_workspace_roadmap(edited, workspace, "ind")
    assert path == workspace.roadmaps_dir / "ind" / roadmap_filename(101) and Roadmap.load(path).road_ids == ["A_in", "B_out"]
    assert not legacy.exists() and backup is not None and Roadmap.load(backup).road_ids == ["A_in"], "the old file is the backup"
    assert find_roadmap_path(101, tmp_path, workspace) == path
    again, second_backup = save_workspace_roadmap(edited.without_road("A_in"), workspace, "ind")
    assert again == path and second_backup == backup and Roadmap.load(backup).road_ids == ["A_in", "B_out"]
    other, none = save_workspace_roadmap(old, workspace, "round")
    assert other == workspace.roadmaps_dir / "round" / roadmap_filename(101) and none is None


def test_edits_keep_the_roadmap_valid_and_leave_the_original_as_it_was() -> None:
    square = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]
    roadmap = Roadmap.empty(5).with_road("A_in", square, HeadingRange(350, 10)).with_road(" B_out ", square, HeadingRange(80, 100))
    roadmap = roadmap.with_transition("A_in", "B_out", "u_turn")
    assert roadmap.road_ids == ["A_in", "B_out"] and roadmap.maneuver("A_in", "B_out") == "u_turn"
    renamed = roadmap.with_road_changed("A_in", new_id="A_entry", heading=(340, 20))
    assert renamed.to_dict()["transitions"] == [{"from": "A_entry", "to": "B_out", "maneuver": "u_turn"}]
    assert renamed.road("A_entry").heading == HeadingRange(340, 20)
    copied = renamed.with_road_copied("B_out").with_road_copied("B_out")
    assert copied.road_ids == ["A_entry", "B_out", "B_out_2", "B_out_3"]
    assert copied.road("B_out_3").polygon == copied.road("B_out").polygon
    removed = copied.without_road("B_out")
    assert removed.transitions == [] and "B_out" not in removed.road_ids
    assert roadmap.with_transition("A_in", "B_out", None).maneuver("A_in", "B_out") == "left"
    with pytest.raises(RoadmapError, match="appears twice"):
        roadmap.with_road("A_in", square, HeadingRange(0, 10))
    with pytest.raises(RoadmapError, match="outside"):
        roadmap.with_road_changed("A_in", heading=(0, 400))
    with pytest.raises(RoadmapError, match=r"No road 'C_in' in the roadmap of location 5 \(it has A_in, B_out\)"):
        roadmap.without_road("C_in")
    assert roadmap.road("A_in").heading == HeadingRange(350, 10) and roadmap.road_ids == ["A_in", "B_out"], "edits copy"


def test_an_edit_keeps_the_keys_the_roadmap_does_not_know() -> None:
    square = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]
    data = Roadmap.empty(5).with_road("A_in", square, HeadingRange(0, 10)).to_dict()
    data["fromMap"] = {"source": "x.osm"}
    data["roads"][0]["lanelets"] = [12, 13]
    edited = Roadmap.from_dict(data).with_road_copied("A_in").with_road_changed("A_in", heading=(5, 15))
    assert edited.extra["fromMap"] == {"source": "x.osm"}
    assert edited.road("A_in").extra["lanelets"] == [12, 13] and edited.road("A_in_2").extra["lanelets"] == [12, 13]
