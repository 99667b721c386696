"""The INTERACTION adapter on a generated folder in the dataset's exact layout."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from intent_core.data import AgentType, detect_dataset, find_recording, find_recordings, load_source
from intent_core.data.interaction import PEDESTRIAN_TRACK_ID_OFFSET
from intent_core.errors import DataFormatError, DatasetFolderError
from intent_core.maps.render import ASPHALT_RGB, CROSSWALK_RGB, GROUND_RGB, MARKING_RGB
from intent_core.workspace import REPO_ROOT, Workspace

SCENARIO = "DR_SMP_Crossing"
# Location numbers from the scenario names alone: 1 + (the first 8 bytes of SHA-256(name),
# big-endian) mod 9999, worked out once by hand with hashlib.
CROSSING = 3657
T_JUNCTION = 3086


@pytest.fixture(scope="module")
def crossing(interaction_dir: Path, tmp_path_factory: pytest.TempPathFactory):
    source = find_recording(interaction_dir, f"{SCENARIO}/000")
    return source, load_source(source, Workspace(tmp_path_factory.mktemp("ws")))


def _copy(interaction_dir: Path, tmp_path: Path) -> Path:
    folder = tmp_path / "copy"
    shutil.copytree(interaction_dir, folder)
    return folder


def test_the_folder_is_detected_and_ids_follow_the_scenarios(interaction_dir: Path) -> None:
    assert detect_dataset(interaction_dir) == "interaction"
    sources = find_recordings(interaction_dir)
    assert [(s.key, s.recording_id) for s in sources] == [
        ("DR_SMP_Crossing/000", CROSSING * 100), ("DR_SMP_Crossing/001", CROSSING * 100 + 1),
        ("DR_SMP_TJunction/000", T_JUNCTION * 100), ("DR_SMP_TJunction/001", T_JUNCTION * 100 + 1),
    ]  # fmt: skip
    assert find_recording(interaction_dir, T_JUNCTION * 100 + 1).key == "DR_SMP_TJunction/001"
    assert find_recording(interaction_dir, "DR_SMP_TJunction/001").recording_id == T_JUNCTION * 100 + 1
    with pytest.raises(DatasetFolderError, match=rf"No recording DR_SMP_X/000 in .* \(found: DR_SMP_Crossing/000 \({CROSSING * 100}\), "):
        find_recording(interaction_dir, "DR_SMP_X/000")


def test_rows_map_to_the_ind_columns(interaction_dir: Path, crossing) -> None:
    _source, recording = crossing
    raw = pd.read_csv(interaction_dir / "recorded_trackfiles" / SCENARIO / "vehicle_tracks_000.csv")
    assert recording.meta.frame_rate_hz == 10.0 and recording.location_id == CROSSING and recording.recording_id == CROSSING * 100
    tracks = recording.tracks.set_index(["trackId", "frame"])
    for _, row in raw.sample(50, random_state=1).iterrows():
        mapped = tracks.loc[(row["track_id"], row["frame_id"] - 1)]
        assert mapped["xCenter"] == row["x"] and mapped["yCenter"] == row["y"]
        assert mapped["heading"] == pytest.approx(np.degrees(row["psi_rad"]) % 360, abs=1e-3)
        assert mapped["length"] == pytest.approx(row["length"]) and mapped["xVelocity"] == pytest.approx(row["vx"])
    # Accelerations: per track, np.gradient of the velocity over the 0.1 s frames (a loop here,
    # the adapter's is vectorised); lon/lat: rotated into the heading.
    for track_id, rows in raw.groupby("track_id"):
        mine = recording.tracks[recording.tracks["trackId"] == track_id]
        if len(rows) > 1:
            np.testing.assert_allclose(mine["xAcceleration"], np.gradient(rows["vx"].to_numpy()) / 0.1, atol=1e-3)
        heading = np.radians(mine["heading"].to_numpy(dtype=float))
        lon = rows["vx"].to_numpy() * np.cos(heading) + rows["vy"].to_numpy() * np.sin(heading)
        np.testing.assert_allclose(mine["lonVelocity"], lon, atol=1e-3)
    meta = recording.tracks_meta.set_index("trackId")
    assert meta.loc[1, "initialFrame"] == raw[raw["track_id"] == 1]["frame_id"].min() - 1
    assert set(meta["class"]) == {"car", "truck", "pedestrian/bicycle"}
    types = dict(zip(meta["class"], meta["agentType"], strict=False))
    assert types == {"car": AgentType.CAR.value, "truck": AgentType.TRUCK_BUS.value, "pedestrian/bicycle": AgentType.PEDESTRIAN.value}


def test_pedestrians_get_offset_ids_no_size_and_their_direction_of_motion(interaction_dir: Path, crossing) -> None:
    _, recording = crossing
    raw = pd.read_csv(interaction_dir / "recorded_trackfiles" / SCENARIO / "pedestrian_tracks_000.csv")
    first = raw["track_id"].iloc[0]
    walker = recording.tracks[recording.tracks["trackId"] == PEDESTRIAN_TRACK_ID_OFFSET + int(first[1:])]
    rows = raw[raw["track_id"] == first]
    assert len(walker) == len(rows) and (walker["width"] == 0).all()
    moving = np.hypot(rows["vx"], rows["vy"]).to_numpy() > 0.2
    expected = np.degrees(np.arctan2(rows["vy"], rows["vx"])).to_numpy() % 360
    np.testing.assert_allclose(walker["heading"].to_numpy()[moving], expected[moving], atol=1e-3)


def test_the_map_is_drawn_as_the_background_under_the_tracks(crossing) -> None:
    _, recording = crossing
    assert recording.background_path is not None and recording.warnings == []
    image = recording.background_image
    assert image is not None and recording.meta.background_m_per_px == pytest.approx(0.1)
    moving = recording.tracks[
        (np.hypot(recording.tracks["xVelocity"], recording.tracks["yVelocity"]) > 3) & (recording.tracks["width"] > 0)
    ]
    u, v = recording.to_background_px(moving["xCenter"].to_numpy(), moving["yCenter"].to_numpy())
    pixels = image[v.astype(int), u.astype(int)].astype(int)
    road_colours = np.array([ASPHALT_RGB, CROSSWALK_RGB, MARKING_RGB])
    on_road = (np.abs(pixels[:, None, :] - road_colours[None]).max(axis=2) <= 30).any(axis=1).mean()
    on_ground = (np.abs(pixels - np.array(GROUND_RGB)).max(axis=1) <= 10).mean()
    assert on_road > 0.97 and on_ground < 0.005


def _timestamps_scaled(lines: list[str], factor: float) -> list[str]:
    """The vehicle CSV's lines with every timestamp_ms multiplied by ``factor``."""
    column = lines[0].split(",").index("timestamp_ms")
    scaled = [lines[0]]
    for line in lines[1:]:
        cells = line.split(",")
        cells[column] = str(round(int(cells[column]) * factor))
        scaled.append(",".join(cells))
    return scaled


def test_bad_files_get_one_sentence_naming_file_column_and_line(interaction_dir: Path, tmp_path: Path) -> None:
    folder = _copy(interaction_dir, tmp_path)
    vehicles = folder / "recorded_trackfiles" / SCENARIO / "vehicle_tracks_000.csv"
    good = vehicles.read_text().splitlines()
    cases = [
        (
            [*good[:2], good[2].replace(",car,", ",spaceship,").replace(",truck,", ",spaceship,"), *good[3:]],
            "column 'agent_type', line 3: unknown agent_type 'spaceship'",
        ),
        (
            [good[0], good[1].replace("1,1,100,", "1,0,0,", 1), *good[2:]],
            "column 'frame_id', line 2: frame_id 0 (INTERACTION's frames start at 1)",
        ),
        ([good[0].replace(",psi_rad", ",yaw"), *good[1:]], "missing column 'psi_rad' (expected the INTERACTION columns track_id"),
        ([*good[:3], good[2], *good[3:]], "track 1 has frame_id 2 twice"),
        # #32: a vehicle id where the pedestrians' ids start would merge with pedestrian P9.
        (
            [good[0], "100009" + good[1][good[1].index(",") :], *good[2:]],
            "column 'track_id', line 2: track id 100009 is outside 0-99999 (ids from 100000 on are the pedestrians')",
        ),
        # #32: timestamps 1 ms apart (1000 Hz) or 1000 s apart (0.001 Hz) are no recording's.
        (_timestamps_scaled(good, 0.01), "column 'timestamp_ms': the timestamps imply 1000 frames per second, outside 1-100"),
        (_timestamps_scaled(good, 10_000), "column 'timestamp_ms': the timestamps imply 0.001 frames per second, outside 1-100"),
    ]
    for lines, expected in cases:
        vehicles.write_text("\n".join(lines) + "\n")
        with pytest.raises(DataFormatError, match=None) as caught:
            load_source(find_recording(folder, f"{SCENARIO}/000"), use_cache=False)
        assert expected in str(caught.value) and str(caught.value).startswith("vehicle_tracks_000.csv"), str(caught.value)
    vehicles.write_text("\n".join(good) + "\n")
    walkers = folder / "recorded_trackfiles" / SCENARIO / "pedestrian_tracks_000.csv"
    text = walkers.read_text().splitlines()
    walkers.write_text("\n".join([text[0], "Q7" + text[1][text[1].index(",") :], *text[2:]]) + "\n")
    with pytest.raises(DataFormatError, match=r"pedestrian_tracks_000.csv, column 'track_id', line 2: track id 'Q7' is not P<number>"):
        load_source(find_recording(folder, f"{SCENARIO}/000"), use_cache=False)


def test_a_missing_or_broken_map_still_loads_with_a_warning(interaction_dir: Path, tmp_path: Path) -> None:
    folder = _copy(interaction_dir, tmp_path)
    (folder / "maps" / f"{SCENARIO}.osm").write_text("<osm><broken")
    recording = load_source(find_recording(folder, f"{SCENARIO}/000"), Workspace(tmp_path / "ws"))
    assert recording.background_path is None
    assert recording.warnings == [
        f"{SCENARIO}.osm: not an XML file (line 1, column 5; expected a lanelet2 OSM map); the tracks are drawn on a plain canvas."
    ]
    (folder / "maps" / f"{SCENARIO}.osm").unlink()
    recording = load_source(find_recording(folder, f"{SCENARIO}/000"), Workspace(tmp_path / "ws"))
    assert recording.warnings == [f"No map maps/{SCENARIO}.osm in {folder}: the tracks are drawn on a plain canvas."]


def test_a_file_number_past_99_is_refused(interaction_dir: Path, tmp_path: Path) -> None:
    folder = _copy(interaction_dir, tmp_path)
    scenario = folder / "recorded_trackfiles" / SCENARIO
    shutil.copy(scenario / "vehicle_tracks_000.csv", scenario / "vehicle_tracks_100.csv")
    with pytest.raises(DatasetFolderError, match=r"DR_SMP_Crossing/vehicle_tracks_100.csv: file number 100 is past 99"):
        find_recordings(folder, "interaction")


@pytest.mark.slow
def test_cli_validates_labels_and_starts_roadmaps_on_interaction(interaction_dir: Path, tmp_path: Path) -> None:
    def run(*args: str) -> subprocess.CompletedProcess:
        env_args = [sys.executable, "-m", "intent_core", *args]
        return subprocess.run(env_args, capture_output=True, text=True, cwd=REPO_ROOT, check=False)

    validate = run("validate", str(interaction_dir), "--workspace", str(tmp_path / "ws"))
    assert validate.returncode == 0, validate.stderr
    lines = validate.stdout.splitlines()
    assert lines[0].startswith(f"DR_SMP_Crossing/000 = recording {CROSSING * 100}  location {CROSSING} (DR_SMP_Crossing)  tracks ")
    assert lines[-1] == f"all 4 recordings in {interaction_dir} are valid (INTERACTION format, detected)"
    out = tmp_path / "labels.csv"
    label = run(
        "label", "--data", str(interaction_dir), "--recording", "DR_SMP_TJunction/1", "--out", str(out), "--workspace", str(tmp_path / "ws")
    )
    assert label.returncode == 0, label.stderr
    assert label.stdout.startswith(
        f"recording {T_JUNCTION * 100 + 1} (location {T_JUNCTION}, roadmap location_{T_JUNCTION}.roadmap.json): "
    )
    assert set(pd.read_csv(out)["recordingId"]) == {T_JUNCTION * 100 + 1}
    roadmap = tmp_path / "r.json"
    started = run("roadmap-from-map", "--data", str(interaction_dir), "--location", str(T_JUNCTION), "--out", str(roadmap))
    assert started.returncode == 0, started.stderr
    assert started.stdout.startswith(f"location {T_JUNCTION} (DR_SMP_TJunction): 6 regions from DR_SMP_TJunction.osm")
    assert "placed with UTM projector at origin (0, 0), offset by the origin" in started.stdout
    wrong = run("label", "--data", str(interaction_dir), "--recording", "nothing/here/7", "--out", str(out))
    assert (
        wrong.returncode == 2
        and "expected a recording id such as 7, or <scenario>/<NNN> for INTERACTION, found 'nothing/here/7'" in wrong.stderr
    )
    no_map = run("roadmap-from-map", "--data", str(interaction_dir), "--location", "3", "--out", str(tmp_path / "x.json"))
    assert (
        no_map.returncode == 1
        and no_map.stderr.strip()
        == f"error: No INTERACTION location 3 in {interaction_dir} (its locations: {CROSSING} (DR_SMP_Crossing), {T_JUNCTION} (DR_SMP_TJunction))."
    )


def test_a_recording_without_rows_loads_empty_with_a_warning(interaction_dir: Path, tmp_path: Path) -> None:
    folder = _copy(interaction_dir, tmp_path)
    scenario = folder / "recorded_trackfiles" / SCENARIO
    header = (scenario / "vehicle_tracks_000.csv").read_text().splitlines()[0]
    (scenario / "vehicle_tracks_000.csv").write_text(header + "\n")
    (scenario / "pedestrian_tracks_000.csv").unlink(missing_ok=True)
    recording = load_source(find_recording(folder, f"{SCENARIO}/000"), Workspace(tmp_path / "ws"))
    assert recording.tracks.empty and recording.tracks_meta.empty
    assert "agentType" in recording.tracks_meta.columns, "the contract's column is there even with no tracks"
    assert "vehicle_tracks_000.csv: no tracks (the recording is empty)." in recording.warnings


def _ids(folder: Path) -> dict[str, int]:
    return {source.key: source.recording_id for source in find_recordings(folder, "interaction")}


def test_a_scenario_folder_added_renamed_or_removed_moves_no_other_recording(interaction_dir: Path, tmp_path: Path) -> None:
    folder = _copy(interaction_dir, tmp_path)
    tracks, maps = folder / "recorded_trackfiles", folder / "maps"
    before = _ids(folder)
    # Sorting first, AAA_New took location 1 and moved every other scenario's numbers before.
    shutil.copytree(tracks / "DR_SMP_TJunction", tracks / "AAA_New")
    shutil.copy(maps / "DR_SMP_TJunction.osm", maps / "AAA_New.osm")
    added = _ids(folder)
    assert {key: number for key, number in added.items() if not key.startswith("AAA_New/")} == before
    assert added["AAA_New/000"] == 4933 * 100 and added["AAA_New/001"] == 4933 * 100 + 1  # SHA-256 of "AAA_New", by hand
    assert detect_dataset(folder) == "interaction" and find_recording(folder, CROSSING * 100).key == "DR_SMP_Crossing/000"
    (tracks / "DR_SMP_TJunction").rename(tracks / "ZZZ_Renamed")
    renamed = _ids(folder)
    assert renamed["DR_SMP_Crossing/000"] == CROSSING * 100 and renamed["AAA_New/000"] == 4933 * 100
    assert renamed["ZZZ_Renamed/000"] == 340 * 100, "a renamed scenario is a new location"
    shutil.rmtree(tracks / "ZZZ_Renamed")
    shutil.rmtree(tracks / "AAA_New")
    assert _ids(folder) == {key: number for key, number in before.items() if key.startswith("DR_SMP_Crossing/")}


def test_a_decision_stays_on_its_recording_when_a_scenario_folder_is_added(interaction_dir: Path, tmp_path: Path, capsys) -> None:
    from intent_core.cli import main
    from intent_core.store import LabelStore

    folder = _copy(interaction_dir, tmp_path)
    store_path, workspace = tmp_path / "labels.sqlite", str(tmp_path / "ws")
    export = ("export", "--data", str(folder), "--store", str(store_path), "--workspace", workspace)
    assert main([*export, "--recording", f"{SCENARIO}/000", "--out", str(tmp_path / "first.csv")]) == 0
    first = pd.read_csv(tmp_path / "first.csv", keep_default_na=False)
    track = first[(first["excluded"] == "") & (first["maneuver"] != "")].iloc[0]
    other = next(m for m in ("straight", "left", "right") if m != track["maneuver"])
    store = LabelStore(store_path)
    row = store.get(CROSSING * 100, int(track["trackId"]))
    store.decide(CROSSING * 100, int(track["trackId"]), expected_version=row.version, annotator="ana", status="corrected", maneuver=other)
    tracks = folder / "recorded_trackfiles"
    shutil.copytree(tracks / "DR_SMP_TJunction", tracks / "AAA_New")
    shutil.copy(folder / "maps" / "DR_SMP_TJunction.osm", folder / "maps" / "AAA_New.osm")
    roadmap = json.loads((folder / f"location_{T_JUNCTION}.roadmap.json").read_text())
    (folder / "location_4933.roadmap.json").write_text(json.dumps({**roadmap, "locationId": 4933}))
    assert main([*export, "--all", "--out", str(tmp_path / "all.csv")]) == 0
    capsys.readouterr()
    labels = pd.read_csv(tmp_path / "all.csv", keep_default_na=False)
    crossing = labels[labels["recordingId"] == CROSSING * 100]
    raw = pd.read_csv(tracks / SCENARIO / "vehicle_tracks_000.csv")
    walkers = tracks / SCENARIO / "pedestrian_tracks_000.csv"
    expected = raw["track_id"].nunique() + (pd.read_csv(walkers)["track_id"].nunique() if walkers.is_file() else 0)
    assert len(crossing) == expected, "the recording keeps its own tracks, nobody else's"
    decided = crossing[crossing["trackId"] == int(track["trackId"])].iloc[0]
    assert (decided["maneuver"], decided["status"], decided["annotator"]) == (other, "corrected", "ana")
    assert (labels["annotator"] == "ana").sum() == 1, "the decision is on no other recording"
    assert set(labels["recordingId"]) == {CROSSING * 100, CROSSING * 100 + 1, T_JUNCTION * 100, T_JUNCTION * 100 + 1, 493300, 493301}


def test_two_scenarios_that_give_one_location_number_are_refused_naming_both(interaction_dir: Path, tmp_path: Path) -> None:
    folder = _copy(interaction_dir, tmp_path)
    # "DR_X7429" was found by a search over names for one whose SHA-256 gives Crossing's number.
    shutil.copytree(folder / "recorded_trackfiles" / SCENARIO, folder / "recorded_trackfiles" / "DR_X7429")
    with pytest.raises(DatasetFolderError) as refused:
        find_recordings(folder)  # detected as INTERACTION all the same
    assert str(refused.value) == (
        f"Scenario folders 'DR_SMP_Crossing' and 'DR_X7429' in {folder / 'recorded_trackfiles'} both give location number "
        f"{CROSSING} (a location's number comes from its folder's name): rename one of them."
    )


def test_the_scenario_names_of_interactions_releases_give_one_number_each() -> None:
    from intent_core.data.interaction import location_number

    released = (
        "DR_CHN_Merging_ZS", "DR_CHN_Merging_ZS0", "DR_CHN_Merging_ZS2", "DR_CHN_Roundabout_LN", "DR_DEU_Merging_MT",
        "DR_DEU_Roundabout_OF", "DR_Intersection_CM", "DR_LaneChange_ET0", "DR_LaneChange_ET1", "DR_Merging_TR0",
        "DR_Merging_TR1", "DR_Roundabout_RW", "DR_USA_Intersection_EP0", "DR_USA_Intersection_EP1", "DR_USA_Intersection_GL",
        "DR_USA_Intersection_MA", "DR_USA_Roundabout_EP", "DR_USA_Roundabout_FT", "DR_USA_Roundabout_SR", "TC_BGR_Intersection_VA",
    )  # fmt: skip
    numbers = [location_number(name) for name in released]
    assert len(set(numbers)) == len(released) and all(1 <= n <= 9999 for n in numbers)
    assert location_number("DR_USA_Roundabout_FT") == 505 and location_number("DR_USA_Intersection_EP0") == 5415, "as the README says"
