"""The sample generator: determinism, consistent derived columns, inD-like behaviour."""

from __future__ import annotations

import filecmp
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from intent_core.data import load_recording
from intent_core.data.recording import grouped_gradient
from intent_core.sample import generate_recording, generate_sample, load_truth
from intent_core.sample.geometry import CROSSING_101, SAMPLE_LOCATIONS, T_JUNCTION_102

FRAME_RATE_HZ = 25.0
# Positions are written with 3 decimals: a central difference of rounded values is off by at most
# 2 * 0.0005 m / (2 / 25 s) = 0.0125 m/s, plus 0.0005 for the rounding of the velocity itself; a
# one-sided difference at a track's ends by twice that.
VELOCITY_TOLERANCE_MPS = 0.0135
END_VELOCITY_TOLERANCE_MPS = 0.0255


@pytest.mark.slow
def test_same_seed_same_output_other_seed_other_output() -> None:
    first = generate_recording(CROSSING_101, 1, seed=7, duration_s=20.0)
    second = generate_recording(CROSSING_101, 1, seed=7, duration_s=20.0)
    other = generate_recording(CROSSING_101, 1, seed=8, duration_s=20.0)
    pd.testing.assert_frame_equal(first.tracks, second.tracks)
    pd.testing.assert_frame_equal(first.truth, second.truth)
    assert not first.tracks["xCenter"].equals(other.tracks["xCenter"])


@pytest.mark.slow
def test_bundled_sample_is_the_generators_output(sample_dir: Path, tmp_path: Path) -> None:
    """``python -m intent_core sample --out data/sample`` reproduces the committed files exactly."""
    generate_sample(tmp_path)
    committed = sorted(path.name for path in sample_dir.iterdir() if path.is_file() and path.name != "README.md")
    fresh = sorted(path.name for path in tmp_path.iterdir() if path.is_file())
    assert committed == fresh
    mismatched = [name for name in fresh if not filecmp.cmp(sample_dir / name, tmp_path / name, shallow=False)]
    assert mismatched == []
    maps = sorted(str(path.relative_to(tmp_path)) for path in tmp_path.rglob("*.osm"))
    assert maps == sorted(str(path.relative_to(sample_dir)) for path in sample_dir.rglob("*.osm"))
    assert len(maps) == len(SAMPLE_LOCATIONS)
    assert [name for name in maps if not filecmp.cmp(sample_dir / name, tmp_path / name, shallow=False)] == []


def test_sample_layout_and_size(sample_dir: Path) -> None:
    splits = json.loads((sample_dir / "splits.json").read_text())
    assert splits == {"train": [1, 2, 4, 5], "test": [3, 6]}
    total_bytes = sum(path.stat().st_size for path in sample_dir.iterdir())
    assert total_bytes < 30 * 1024 * 1024  # queues at the junction (gap acceptance) keep vehicles in view longer
    locations = {load_recording(sample_dir, rid, use_cache=False).location_id for rid in (1, 3, 4, 6)}
    assert locations == {101, 102}


@pytest.fixture(scope="module")
def crossing_recording():
    return load_recording(Path(__file__).resolve().parents[2] / "data" / "sample", 1, use_cache=False)


def _per_track_gradient(tracks, column: str) -> np.ndarray:
    """``np.gradient`` of ``column`` over each track's own rows (frames ascending), per second:
    computed apart from the generator's vectorised helper."""
    derived = np.zeros(len(tracks))
    for _, rows in tracks.groupby("trackId").indices.items():
        if len(rows) > 1:
            derived[rows] = np.gradient(tracks[column].to_numpy(dtype=float)[rows]) * FRAME_RATE_HZ
    return derived


def test_velocities_and_accelerations_are_derivatives_of_positions(crossing_recording) -> None:
    tracks = crossing_recording.tracks
    group = tracks["trackId"].to_numpy()
    interior = np.zeros(len(group), dtype=bool)
    interior[1:-1] = (group[1:-1] == group[:-2]) & (group[1:-1] == group[2:])
    for position, velocity in (("xCenter", "xVelocity"), ("yCenter", "yVelocity")):
        error = np.abs(_per_track_gradient(tracks, position) - tracks[velocity].to_numpy())
        assert error[interior].max() < VELOCITY_TOLERANCE_MPS
        assert error.max() < END_VELOCITY_TOLERANCE_MPS
    for velocity, acceleration in (("xVelocity", "xAcceleration"), ("yVelocity", "yAcceleration")):
        # Velocities are rounded to 1 mm/s, so their derivative carries up to 0.0125 m/s^2 of noise.
        error = np.abs(_per_track_gradient(tracks, velocity) - tracks[acceleration].to_numpy())
        assert error[interior].max() < 0.0135


def test_grouped_gradient_is_numpys_gradient_within_each_group() -> None:
    rng = np.random.default_rng(0)
    group = np.repeat([3, 5, 6, 9], [4, 1, 2, 7])
    values = rng.normal(size=len(group))
    expected = np.concatenate([np.gradient(values[group == g]) if (group == g).sum() > 1 else np.zeros(1) for g in (3, 5, 6, 9)])
    np.testing.assert_allclose(grouped_gradient(values, group), expected)


def test_lon_lat_components_agree_with_heading(crossing_recording) -> None:
    tracks = crossing_recording.tracks
    heading = np.radians(tracks["heading"].to_numpy())
    vx, vy = tracks["xVelocity"].to_numpy(), tracks["yVelocity"].to_numpy()
    np.testing.assert_allclose(tracks["lonVelocity"], vx * np.cos(heading) + vy * np.sin(heading), atol=0.002)
    np.testing.assert_allclose(tracks["latVelocity"], -vx * np.sin(heading) + vy * np.cos(heading), atol=0.002)
    ax, ay = tracks["xAcceleration"].to_numpy(), tracks["yAcceleration"].to_numpy()
    np.testing.assert_allclose(tracks["lonAcceleration"], ax * np.cos(heading) + ay * np.sin(heading), atol=0.002)
    # Moving vehicles head where they go: the lateral velocity is small against the speed.
    speed = np.hypot(vx, vy)
    moving = speed > 2.0
    assert np.abs(tracks["latVelocity"].to_numpy()[moving] / speed[moving]).max() < 0.1


def test_track_lifetime_and_tracks_meta_match_tracks(crossing_recording) -> None:
    tracks, meta = crossing_recording.tracks, crossing_recording.tracks_meta
    grouped = tracks.groupby("trackId")["frame"]
    np.testing.assert_array_equal(grouped.min().to_numpy(), meta["initialFrame"].to_numpy())
    np.testing.assert_array_equal(grouped.max().to_numpy(), meta["finalFrame"].to_numpy())
    np.testing.assert_array_equal(grouped.size().to_numpy(), meta["numFrames"].to_numpy())
    assert (grouped.diff().dropna() == 1).all(), "each track's frames are consecutive"
    lifetime = tracks["frame"] - tracks["trackId"].map(meta.set_index("trackId")["initialFrame"])
    np.testing.assert_array_equal(tracks["trackLifetime"].to_numpy(), lifetime.to_numpy())
    vru = meta["class"].isin(["pedestrian", "bicycle"])
    assert (meta.loc[vru, ["width", "length"]] == 0).all().all()
    assert (meta.loc[~vru, "length"] > 3.5).all()
    rec_meta = crossing_recording.meta
    assert rec_meta.num_tracks == len(meta)
    assert rec_meta.num_vrus == int(vru.sum())


def _truth_with_tracks(recording, data_dir: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    truth = load_truth(data_dir, recording.recording_id)
    return truth, recording.tracks.merge(truth[["trackId", "class", "maneuver", "parked"]], on="trackId")


def test_traffic_behaves_like_ind(sample_dir: Path) -> None:
    all_truth = []
    slow_turn_checks = []
    for recording_id in range(1, 7):
        recording = load_recording(sample_dir, recording_id, use_cache=False)
        truth, rows = _truth_with_tracks(recording, sample_dir)
        all_truth.append(truth)
        location = next(loc for loc in SAMPLE_LOCATIONS if loc.location_id == recording.location_id)
        centre = location.center
        distance = np.hypot(rows["xCenter"] - centre[0], rows["yCenter"] - centre[1])
        speed = np.hypot(rows["xVelocity"], rows["yVelocity"])
        in_junction = (distance < location.junction_radius_m) & rows["class"].isin(["car"])
        by_maneuver = speed[in_junction].groupby(rows.loc[in_junction, "maneuver"]).median()
        slow_turn_checks.append(by_maneuver)
        # Tracks begin at the edge of the view: most vehicles' first position is near the border.
        firsts = rows[rows["class"] == "car"].groupby("trackId").first()
        near_border = (
            (firsts["xCenter"] < 3)
            | (firsts["xCenter"] > location.view_width_m - 3)
            | (firsts["yCenter"] > -3)
            | (firsts["yCenter"] < -location.view_height_m + 3)
        )
        assert near_border.mean() > 0.7
    truth = pd.concat(all_truth)
    vehicles = truth[truth["class"].isin(["car", "truck_bus"]) & (truth["parked"] == 0)]
    assert set(vehicles["maneuver"]) == {"straight", "left", "right"}
    assert (vehicles["maneuver"].value_counts() > 40).all()
    assert set(truth["class"]) == {"car", "truck_bus", "pedestrian", "bicycle"}
    assert (truth.groupby("recordingId")["parked"].sum() >= 1).all()
    # Drivers stop to yield; one per recording waits about half a minute.
    assert (vehicles["maxWaitS"] > 1.0).mean() > 0.2
    assert (vehicles.groupby("recordingId")["maxWaitS"].max() >= 27.0).all()
    for medians in slow_turn_checks:
        # Right turns are tight and slow, left turns wider, straight fastest.
        assert medians["right"] < medians["straight"]
        assert medians["left"] < medians["straight"]


def test_locations_are_not_axis_aligned() -> None:
    for location in (CROSSING_101, T_JUNCTION_102):
        assert all(arm.angle_deg % 90 > 5 and arm.angle_deg % 90 < 85 for arm in location.arms)
    assert len(CROSSING_101.arms) == 4 and len(T_JUNCTION_102.arms) == 3


def test_speeds_vary_between_drivers(crossing_recording) -> None:
    tracks = crossing_recording.tracks.merge(crossing_recording.tracks_meta[["trackId", "class"]], on="trackId")
    cars = tracks[tracks["class"] == "car"]
    top_speed = np.hypot(cars["xVelocity"], cars["yVelocity"]).groupby(cars["trackId"]).max()
    assert top_speed.std() > 0.8
    assert 7.0 < top_speed.median() < 15.0


MOTOR_VEHICLE_CLASSES = ("car", "truck_bus", "van", "motorcycle")


def _overlapping_pairs(tracks: pd.DataFrame, motor_tracks: set[int]) -> list[tuple[int, int, int]]:
    """(frame, track, track) of every pair of motor-vehicle boxes that intersect, computed with
    shapely from the written tracks (apart from the simulation)."""
    import shapely

    rows = tracks[tracks["trackId"].isin(motor_tracks)].sort_values(["frame", "trackId"])
    frames = rows["frame"].to_numpy()
    x, y = rows["xCenter"].to_numpy(), rows["yCenter"].to_numpy()
    # Pairs within one frame whose centres are closer than the longest possible half diagonals.
    half_diagonal = np.hypot(rows["length"].to_numpy(), rows["width"].to_numpy()) / 2
    starts = np.searchsorted(frames, np.unique(frames))
    ends = np.append(starts[1:], len(frames))
    first_index, second_index = [], []
    for start, end in zip(starts, ends, strict=True):  # per frame, a handful of agents
        local = np.arange(start, end)
        a, b = np.triu_indices(len(local), k=1)
        close = np.hypot(x[local[a]] - x[local[b]], y[local[a]] - y[local[b]]) < half_diagonal[local[a]] + half_diagonal[local[b]]
        first_index.append(local[a][close])
        second_index.append(local[b][close])
    first, second = np.concatenate(first_index), np.concatenate(second_index)
    heading = np.radians(rows["heading"].to_numpy())
    forward = np.stack([np.cos(heading), np.sin(heading)], axis=1)
    left = np.stack([-forward[:, 1], forward[:, 0]], axis=1)
    half_length = (rows["length"].to_numpy() / 2)[:, None]
    half_width = (rows["width"].to_numpy() / 2)[:, None]
    centre = np.stack([x, y], axis=1)
    # Front left, front right, rear right, rear left.
    corners = np.stack(
        [centre + along * half_length * forward + side * half_width * left for along, side in ((1, 1), (1, -1), (-1, -1), (-1, 1))],
        axis=1,
    )
    boxes = shapely.polygons(corners)
    hits = shapely.intersects(boxes[first], boxes[second])
    track = rows["trackId"].to_numpy()
    return list(zip(frames[first[hits]].tolist(), track[first[hits]].tolist(), track[second[hits]].tolist(), strict=True))


@pytest.mark.slow
def test_no_two_vehicle_boxes_overlap_in_any_frame_of_the_bundled_sample(sample_dir: Path) -> None:
    """Gap acceptance in the junction: turning traffic yields to oncoming traffic, the minor arms
    to the major road, so no two vehicles ever drive through each other."""
    for recording_id in range(1, 7):
        recording = load_recording(sample_dir, recording_id, use_cache=False)
        meta = recording.tracks_meta
        motor = set(meta.loc[meta["class"].isin(MOTOR_VEHICLE_CLASSES), "trackId"].astype(int))
        overlaps = _overlapping_pairs(recording.tracks, motor)
        pairs = sorted({(a, b) for _, a, b in overlaps})
        assert overlaps == [], f"recording {recording_id}: {len(pairs)} pairs overlap in {len(overlaps)} frames, e.g. {overlaps[:3]}"


def test_the_overlap_check_finds_two_boxes_driven_into_each_other(sample_dir: Path) -> None:
    recording = load_recording(sample_dir, 1, use_cache=False)
    tracks = recording.tracks.copy()
    meta = recording.tracks_meta
    cars = meta.loc[meta["class"] == "car", "trackId"].astype(int).tolist()
    first_rows = tracks[tracks["trackId"] == cars[0]]
    # Put a second car on the first one's position, half a car length ahead, in one frame.
    frame = int(first_rows["frame"].iloc[len(first_rows) // 2])
    source = first_rows[first_rows["frame"] == frame].iloc[0]
    other = tracks.index[(tracks["trackId"] == cars[1])][0]
    heading = np.radians(source["heading"])
    tracks.loc[other, ["frame", "xCenter", "yCenter", "heading"]] = [
        frame,
        source["xCenter"] + np.cos(heading) * source["length"] * 0.5,
        source["yCenter"] + np.sin(heading) * source["length"] * 0.5,
        source["heading"],
    ]
    overlaps = _overlapping_pairs(tracks, {cars[0], cars[1]})
    assert (frame, min(cars[0], cars[1]), max(cars[0], cars[1])) in [(f, min(a, b), max(a, b)) for f, a, b in overlaps]


def test_routes_conflict_where_they_cross_or_merge() -> None:
    from intent_core.sample.geometry import vehicle_path
    from intent_core.sample.traffic import AgentPlan, route_conflicts

    location = CROSSING_101
    arm = {a.name: a for a in location.arms}

    def plan(entry: str, exit_: str) -> AgentPlan:
        return AgentPlan(
            agent_class="car", path=vehicle_path(location, arm[entry], arm[exit_]), length_m=4.5, width_m=1.8, spawn_time_s=0.0,
            cruise_mps=12.0, lateral_accel_mps2=2.5, accel_mps2=1.5, entry_lane=location.arm_index(entry),
            exit_lane=location.arm_index(exit_),
        )  # fmt: skip

    routes = [("W", "E"), ("E", "W"), ("N", "S"), ("W", "N"), ("W", "S"), ("S", "E")]
    conflicts = route_conflicts([plan(*route) for route in routes])
    index = {route: k for k, route in enumerate(routes)}

    def conflict(a: tuple[str, str], b: tuple[str, str]) -> bool:
        return bool(conflicts[index[a], index[b]])

    assert not conflict(("W", "E"), ("E", "W")), "opposite straight lanes run side by side"
    assert conflict(("W", "E"), ("N", "S")), "the minor road crosses the major one"
    assert conflict(("W", "N"), ("E", "W")), "a left turn crosses the oncoming lane"
    assert not conflict(("W", "E"), ("W", "N")) and not conflict(("W", "N"), ("W", "S")), "one entry lane: car following"
    assert conflict(("S", "E"), ("W", "E")), "two entries merging into one exit lane conflict"
    assert (conflicts == conflicts.T).all() and not conflicts.diagonal().any()


def _all_but_the_move(plan) -> tuple:
    """Every scalar of a vehicle's plan but its move over before a turn, and its path's points."""
    from dataclasses import fields

    values = tuple(getattr(plan, f.name) for f in fields(plan) if f.name not in ("turn_bias_m", "path", "speed_profile_mps"))
    return (*values, plan.path.points_m.tobytes())


def test_turn_bias_scale_moves_only_how_far_turning_drivers_move_over() -> None:
    """#28: the same vehicles, routes and speeds, with the move over before a turn scaled (0: none)."""
    from intent_core.sample.traffic import TrafficSettings, plan_vehicles

    def plans(scale: float) -> list:
        return plan_vehicles(CROSSING_101, np.random.default_rng(5), TrafficSettings(turn_bias_scale=scale), 60.0)

    usual, none, half = plans(1.0), plans(0.0), plans(0.5)
    assert len(usual) == len(none) == len(half) > 10
    for plan, flat, halved in zip(usual, none, half, strict=True):
        assert _all_but_the_move(flat) == _all_but_the_move(plan) == _all_but_the_move(halved)
        assert flat.turn_bias_m == 0.0
        assert halved.turn_bias_m == pytest.approx(plan.turn_bias_m / 2)
    # Left turns move left (negative: towards the lane's inner edge), right ones right, by 0.25-0.6 m.
    by_maneuver = {m: [abs(p.turn_bias_m) for p in usual if p.maneuver == m] for m in ("left", "right", "straight")}
    assert all(0.25 <= b <= 0.6 for m in ("left", "right") for b in by_maneuver[m]) and by_maneuver["left"] and by_maneuver["right"]
    assert all(p.turn_bias_m < 0 for p in usual if p.maneuver == "left") and set(by_maneuver["straight"]) == {0.0}


def test_turn_move_share_keeps_the_move_for_that_share_of_turning_drivers_only() -> None:
    """#28: at a share, that many turning drivers move over as before and the rest not at all; the
    vehicles, routes and speeds stay the same, and so do the movers' distances."""
    from intent_core.sample.traffic import TrafficSettings, plan_vehicles

    def plans(share: float) -> list:
        return plan_vehicles(CROSSING_101, np.random.default_rng(5), TrafficSettings(turn_move_share=share), 600.0)

    usual, half, none = plans(1.0), plans(0.5), plans(0.0)
    assert [_all_but_the_move(p) for p in usual] == [_all_but_the_move(p) for p in half] == [_all_but_the_move(p) for p in none]
    turning = [index for index, plan in enumerate(usual) if plan.maneuver in ("left", "right")]
    assert len(turning) > 100
    assert all(none[index].turn_bias_m == 0.0 for index in turning)
    moved = [index for index in turning if half[index].turn_bias_m != 0.0]
    assert all(half[index].turn_bias_m == usual[index].turn_bias_m for index in moved)
    # Binomial(n, 0.5): within 4 standard deviations of half.
    assert abs(len(moved) - len(turning) / 2) < 4 * (len(turning) * 0.25) ** 0.5
    assert 0 < len(moved) < len(turning)


@pytest.mark.slow
@pytest.mark.parametrize("location_id", [106, 107])
def test_a_roundabouts_traffic_labels_as_its_truth_and_no_two_cars_drive_through_each_other(location_id: int, tmp_path: Path) -> None:
    """#28's generated roundabouts: drivers give way to the ring and follow each other round it,
    and the automatic labels of the roadmap the generator ships agree with the routes driven."""
    from intent_core.labelling.pipeline import label_recording
    from intent_core.sample.geometry import locations_by_id

    (location,) = locations_by_id([location_id])
    generate_sample(tmp_path, locations=(location,), recordings_per_location=1)
    recording = load_recording(tmp_path, 1, use_cache=False)
    meta = recording.tracks_meta
    cars = set(meta.loc[meta["class"] == "car", "trackId"].astype(int))
    overlaps = _overlapping_pairs(recording.tracks, cars)
    assert overlaps == [], f"{len({(a, b) for _, a, b in overlaps})} pairs of cars overlap, e.g. {overlaps[:3]}"

    labels = label_recording(recording, location.roadmap()).labels.set_index("trackId")
    truth = load_truth(tmp_path, 1).set_index("trackId")
    crossing = truth[(truth["crossesJunction"] == 1) & truth["class"].isin(MOTOR_VEHICLE_CLASSES)]
    assert len(crossing) >= 20
    assert set(crossing["maneuver"]) == {location.true_maneuver(a, b) for a, b in location.routes()}
    assert (labels.loc[crossing.index, "maneuver"] == crossing["maneuver"]).all()
    # Some wait for a gap in the ring, and nobody stands for good.
    assert (crossing["maxWaitS"] > 1.0).sum() >= 3
    assert crossing["maxWaitS"].max() < 90.0
