"""Junction-relative inputs (#28): what they measure on a hand-made junction, and that moving and
rotating a junction with its tracks leaves the encoded windows unchanged."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from intent_core.data import load_recording
from intent_core.experiments.drawing import cut_back, moved, one_polygon_per_arm
from intent_core.labelling import label_recording
from intent_core.model.features import ENCODING_JUNCTION, FRAME_DEPENDENT_COLUMNS
from intent_core.model.junction import ALL_JUNCTION_COLUMNS, JunctionGeometry, junction_columns, past_exit, with_junction_columns
from intent_core.model.settings import WindowConfig
from intent_core.model.windows import build_windows
from intent_core.roadmap import HeadingRange, Road, Roadmap
from intent_core.sample.geometry import CROSSING_101


def _rect(x0: float, y0: float, x1: float, y1: float) -> tuple[tuple[float, float], ...]:
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


def _plus_junction() -> Roadmap:
    """Four arms around (0, 0), right-hand traffic, lanes 4 m wide, roads from 5 to 50 m out.
    W_in carries eastbound traffic in y in [-4, 0]; N_out leaves north in x in [0, 4]."""
    roads = [
        Road("W_in", _rect(-50, -4, -5, 0), HeadingRange(330, 30)),
        Road("W_out", _rect(-50, 0, -5, 4), HeadingRange(150, 210)),
        Road("E_in", _rect(5, 0, 50, 4), HeadingRange(150, 210)),
        Road("E_out", _rect(5, -4, 50, 0), HeadingRange(330, 30)),
        Road("S_in", _rect(0, -50, 4, -5), HeadingRange(60, 120)),
        Road("S_out", _rect(-4, -50, 0, -5), HeadingRange(240, 300)),
        Road("N_in", _rect(-4, 5, 0, 50), HeadingRange(240, 300)),
        Road("N_out", _rect(0, 5, 4, 50), HeadingRange(60, 120)),
    ]
    return Roadmap(location_id=1, roads=roads)


def _tracks(x: list[float], y: list[float], heading: list[float], track_id: int = 1) -> pd.DataFrame:
    return pd.DataFrame({"trackId": track_id, "frame": np.arange(len(x)), "xCenter": x, "yCenter": y, "heading": heading})


def test_the_centre_and_the_entry_and_exit_roads_come_from_the_roads_axes() -> None:
    geometry = JunctionGeometry.of(_plus_junction())
    np.testing.assert_allclose(geometry.centre_m, [0.0, 0.0], atol=1e-9)
    assert geometry.inbound.tolist() == [True, False, True, False, True, False, True, False]
    assert geometry.arm_count == 4
    np.testing.assert_allclose(geometry.inner_m[0], [-5.0, -2.0])  # W_in's axis at its inner end
    np.testing.assert_allclose(geometry.inner_m[7], [2.0, 5.0])  # N_out's axis where it starts


def test_a_vehicle_approaching_from_the_west_sees_the_junction_ahead_and_each_exit_where_it_is() -> None:
    # 20 m west of the centre in W_in's lane centre (y = -2), heading east (0 degrees).
    columns = junction_columns(_tracks([-20.0], [-2.0], [0.0]), _plus_junction()).iloc[0]
    assert columns["jCentreFwd"] == pytest.approx(20.0)
    assert columns["jCentreLat"] == pytest.approx(2.0)  # the centre lies 2 m to its left
    assert columns["jEntryTurn"] == pytest.approx(0.0)
    assert columns["jEntryAlong"] == pytest.approx(15.0)  # W_in ends at x = -5
    assert columns["jEntryAcross"] == pytest.approx(0.0)  # on W_in's axis
    assert columns["jArms"] == 4
    assert (columns["jExitStraight"], columns["jExitLeft"], columns["jExitRight"]) == (1, 1, 1)
    assert columns["jExitLeftTurn"] == pytest.approx(math.pi / 2)  # N_out runs at 90 degrees
    assert columns["jExitRightTurn"] == pytest.approx(-math.pi / 2)
    assert columns["jExitStraightTurn"] == pytest.approx(0.0, abs=1e-6)
    # 30 degrees into a left turn, the left exit is 60 degrees away and the straight one 30 to the right.
    turned = junction_columns(_tracks([-20.0, -3.0], [-2.0, -1.0], [0.0, 30.0]), _plus_junction()).iloc[1]
    assert turned["jExitLeftTurn"] == pytest.approx(math.radians(60.0))
    assert turned["jExitStraightTurn"] == pytest.approx(math.radians(-30.0))


def test_the_entry_road_is_kept_through_the_junction_and_a_missing_exit_is_absent() -> None:
    roadmap = _plus_junction()
    roadmap = Roadmap(location_id=1, roads=[r for r in roadmap.roads if r.id != "N_out"])  # no left exit from the west
    # On W_in, then in the box turning left (no road), then 30 degrees into the turn.
    tracks = _tracks([-20.0, -6.0, -1.0], [-2.0, -2.0, -1.0], [0.0, 0.0, 30.0])
    columns = junction_columns(tracks, roadmap)
    assert columns["jEntryTurn"].iloc[2] == pytest.approx(math.radians(30.0))
    assert columns["jEntryAlong"].iloc[2] == pytest.approx(-4.0)  # 4 m past W_in's inner end
    assert columns["jExitLeft"].tolist() == [0.0, 0.0, 0.0]
    assert columns["jExitLeftTurn"].tolist() == [0.0, 0.0, 0.0]
    assert columns["jExitRightTurn"].iloc[2] == pytest.approx(math.radians(-120.0))
    assert columns["jArms"].iloc[0] == 4


def _eastbound(y: float, track_id: int, speed_mps: float = 10.0) -> pd.DataFrame:
    """A track on W_in at ``y``, 40 frames from 45 to 6 m before the junction, at ``speed_mps``."""
    x = np.linspace(-50.0, -11.0, 40)
    tracks = _tracks(x.tolist(), [y] * 40, [0.0] * 40, track_id=track_id)
    return tracks.assign(xVelocity=speed_mps, yVelocity=0.0)


def test_the_offset_from_the_traffic_is_measured_from_the_median_line_of_the_moving_vehicles() -> None:
    # W_in's axis is y = -2. Three cars drive at y = -2.5, -2.4 and -2.6; one more at y = -1.5.
    # A parked car at the kerb and a cyclist beside it (not a vehicle) do not count.
    tracks = pd.concat(
        [_eastbound(y, track_id) for track_id, y in enumerate([-2.5, -2.4, -2.6, -1.5], start=1)]
        + [_eastbound(-3.9, 5, speed_mps=0.0), _eastbound(-3.6, 6, speed_mps=5.0)],
        ignore_index=True,
    )
    vehicles = (tracks["trackId"] != 6).to_numpy()
    columns = junction_columns(tracks, _plus_junction(), traffic=vehicles)
    # The median over the counted rows is y = -2.45 (half the rows at -2.5 and below): the line.
    by_track = columns.assign(trackId=tracks["trackId"]).groupby("trackId")
    np.testing.assert_allclose(by_track["jEntryAcross"].first().to_numpy(), [-0.5, -0.4, -0.6, 0.5, -1.9, -1.6], atol=1e-5)
    np.testing.assert_allclose(by_track["jEntryAcrossTraffic"].first().to_numpy(), [-0.05, 0.05, -0.15, 0.95, -1.45, -1.15], atol=1e-5)
    # Every row counted (no vehicle mask, no speeds): the parked car and the cyclist pull the line
    # right, to y = -2.55.
    unmasked = junction_columns(tracks.drop(columns=["xVelocity", "yVelocity"]), _plus_junction())
    assert unmasked["jEntryAcrossTraffic"].iloc[0] == pytest.approx(0.05, abs=1e-5)
    # A road with too few counted rows keeps its axis as the line.
    lone = junction_columns(_eastbound(-1.5, 1).iloc[:10], _plus_junction())
    np.testing.assert_allclose(lone["jEntryAcrossTraffic"], lone["jEntryAcross"])


def _along_x(x_far: np.ndarray, y_far: float, x_near: np.ndarray, y_near: float, heading: float, track_id: int) -> pd.DataFrame:
    """A moving track at ``y_far`` over ``x_far``, then at ``y_near`` over ``x_near``."""
    x = np.concatenate([x_far, x_near]).tolist()
    y = [y_far] * len(x_far) + [y_near] * len(x_near)
    return _tracks(x, y, [heading] * len(x), track_id=track_id).assign(xVelocity=10.0, yVelocity=0.0)


def test_where_the_view_ends_within_30_m_of_the_junction_the_line_comes_from_10_m_on() -> None:
    """#28: a view that shows less than 30 m of an entry road before its inner end still gives that
    road the traffic's line (from 10 m on), not the polygon's axis; the rows nearer than 10 m, where
    turning traffic has moved over, stay out of it, and a road seen from 30 m on keeps that line."""
    # W_in (inner end x = -5, axis y = -2): seen from 29 m before its end only. Four cars drive at
    # y = -2.5, -2.4, -2.6 and -1.5 until 11 m before it, then all move over to y = -3.5.
    near_only = [
        _along_x(np.linspace(-34.0, -16.0, 19), y, np.linspace(-14.5, -11.0, 5), -3.5, 0.0, track_id)
        for track_id, y in enumerate([-2.5, -2.4, -2.6, -1.5], start=1)
    ]
    # E_in (inner end x = 5, axis y = 2, westbound): seen from 45 m; at y = 2.5 from 30 m out,
    # at y = 3.5 nearer (most of its rows from 10 m on).
    seen_far = [_along_x(np.linspace(50.0, 35.5, 30), 2.5, np.linspace(34.0, 15.0, 40), 3.5, 180.0, 10 + i) for i in range(2)]
    tracks = pd.concat(near_only + seen_far, ignore_index=True)
    columns = junction_columns(tracks, _plus_junction()).assign(trackId=tracks["trackId"])
    first = columns.groupby("trackId").first()
    # W_in's line is the median of the rows from 10 m on, y = -2.45 (the axis would give -0.5, ...).
    np.testing.assert_allclose(first.loc[[1, 2, 3, 4], "jEntryAcross"], [-0.5, -0.4, -0.6, 0.5], atol=1e-5)
    np.testing.assert_allclose(first.loc[[1, 2, 3, 4], "jEntryAcrossTraffic"], [-0.05, 0.05, -0.15, 0.95], atol=1e-5)
    # E_in's line is its traffic from 30 m on (y = 2.5), not the nearer rows at 3.5.
    far = columns[columns["trackId"] >= 10]
    np.testing.assert_allclose(far["jEntryAcrossTraffic"].iloc[:30], 0.0, atol=1e-5)
    np.testing.assert_allclose(far["jEntryAcrossTraffic"].iloc[30:70], -1.0, atol=1e-5)


def test_the_traffic_set_reads_the_same_however_the_roads_were_drawn(small_dataset_dir) -> None:
    """#28: one polygon per arm for both directions, or every polygon 0.3 m off, moves the entry
    road's axis under the tracks (the entry set's offset), not the line the traffic drives."""
    recording = load_recording(small_dataset_dir, 7)
    drawn = CROSSING_101.roadmap()
    labels = label_recording(recording, drawn).labels
    traffic = WindowConfig(feature_set="traffic", encoding=ENCODING_JUNCTION, stride_frames=4)
    entry = WindowConfig(feature_set="entry", encoding=ENCODING_JUNCTION, stride_frames=4)

    def windows(config: WindowConfig, roadmap: Roadmap) -> np.ndarray:
        return config.encode(build_windows(with_junction_columns(recording, roadmap), labels, config).features)

    merged, off = one_polygon_per_arm(drawn), moved(drawn, (0.3, 0.3))
    pd.testing.assert_frame_equal(label_recording(recording, merged).labels, labels)  # RLA tells the directions apart
    assert len(windows(traffic, drawn)) > 100
    np.testing.assert_allclose(windows(traffic, merged), windows(traffic, drawn), atol=0.01, rtol=0)
    across, traffic_across = entry.input_names.index("jEntryAcross"), traffic.input_names.index("jEntryAcrossTraffic")
    np.testing.assert_allclose(
        windows(traffic, off)[:, :, traffic_across], windows(traffic, drawn)[:, :, traffic_across], atol=0.02, rtol=0
    )
    # The axis did move: by half a road with one polygon per arm, and by the shift across each road.
    assert np.median(windows(entry, merged)[:, :, across] - windows(entry, drawn)[:, :, across]) < -1.0
    assert np.median(np.abs(windows(entry, off)[:, :, across] - windows(entry, drawn)[:, :, across])) > 0.1


def test_the_centred_set_reads_the_same_wherever_the_roads_end(small_dataset_dir) -> None:
    """#28: roads drawn up to the junction's edge (a lanelet2 map's, most annotators') instead of
    over its centre (the generator's) move the inner end the traffic set measures along from, by
    the junction's radius, not the centre the centred set measures from."""
    recording = load_recording(small_dataset_dir, 7)
    drawn = CROSSING_101.roadmap()
    labels = label_recording(recording, drawn).labels
    centred = WindowConfig(feature_set="centred", encoding=ENCODING_JUNCTION, stride_frames=4)
    traffic = WindowConfig(feature_set="traffic", encoding=ENCODING_JUNCTION, stride_frames=4)
    edge = cut_back(drawn, JunctionGeometry.of(drawn).centre_m, CROSSING_101.junction_radius_m)

    def windows(config: WindowConfig, roadmap: Roadmap) -> np.ndarray:
        return config.encode(build_windows(with_junction_columns(recording, roadmap), labels, config).features)

    assert len(windows(centred, drawn)) > 100
    np.testing.assert_allclose(windows(centred, edge), windows(centred, drawn), atol=0.05, rtol=0)
    along = traffic.input_names.index("jEntryAlong")
    assert np.median(windows(traffic, drawn)[:, :, along] - windows(traffic, edge)[:, :, along]) > 8.0


def test_a_track_first_seen_off_every_road_takes_the_nearest_entry_road_its_heading_fits() -> None:
    # 60 m south (past S_in's far end), heading north: S_in, not W_in or the others.
    columns = junction_columns(_tracks([2.0], [-60.0], [90.0]), _plus_junction()).iloc[0]
    assert columns["jEntryAlong"] == pytest.approx(55.0)
    assert columns["jEntryTurn"] == pytest.approx(0.0)


def test_past_exit_starts_where_the_track_first_occupies_an_exit_road_alone() -> None:
    tracks = pd.concat(
        [
            _tracks([-20.0, -1.0, 2.0, 2.0, 2.0], [-2.0, -1.0, 3.0, 10.0, 60.0], [0.0, 45.0, 90.0, 90.0, 90.0], track_id=1),
            _tracks([-20.0, -10.0], [-2.0, -2.0], [0.0, 0.0], track_id=2),
        ],
        ignore_index=True,
    )
    assert past_exit(tracks, _plus_junction()).tolist() == [False, False, False, True, True, False, False]


def _rigid(recording_tracks: pd.DataFrame, roadmap: Roadmap, angle_deg: float, shift: tuple[float, float]) -> tuple[pd.DataFrame, Roadmap]:
    """Tracks and roadmap rotated by ``angle_deg`` about the origin, then moved by ``shift``."""
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))

    def move(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return c * x - s * y + shift[0], s * x + c * y + shift[1]

    tracks = recording_tracks.copy()
    tracks["xCenter"], tracks["yCenter"] = move(tracks["xCenter"].to_numpy(), tracks["yCenter"].to_numpy())
    # In float64: the loader's float32 heading, turned in float32, would move by up to 3e-5 degrees.
    tracks["heading"] = (tracks["heading"].astype(float) + angle_deg) % 360.0
    for vx, vy in (("xVelocity", "yVelocity"), ("xAcceleration", "yAcceleration")):
        tracks[vx], tracks[vy] = c * tracks[vx] - s * tracks[vy], s * tracks[vx] + c * tracks[vy]
    roads = []
    for road in roadmap.roads:
        xs, ys = move(*np.asarray(road.polygon, dtype=float).T)
        heading = HeadingRange((road.heading.lo_deg + angle_deg) % 360.0, (road.heading.hi_deg + angle_deg) % 360.0)
        roads.append(Road(road.id, tuple(zip(xs.tolist(), ys.tolist(), strict=True)), heading))
    return tracks, Roadmap(location_id=roadmap.location_id, roads=roads)


@pytest.mark.parametrize("feature_set", ["junction", "entry", "traffic", "centred"])
@pytest.mark.parametrize(("angle_deg", "shift"), [(0.0, (250.0, -80.0)), (73.0, (-40.0, 15.0)), (200.0, (1000.0, 1000.0))])
def test_the_encoded_windows_are_the_same_when_the_junction_and_its_tracks_are_moved_and_rotated(
    small_dataset_dir, angle_deg: float, shift: tuple[float, float], feature_set: str
) -> None:
    recording = load_recording(small_dataset_dir, 7)
    roadmap = CROSSING_101.roadmap()
    labels = label_recording(recording, roadmap).labels
    config = WindowConfig(feature_set=feature_set, encoding=ENCODING_JUNCTION, stride_frames=4)
    original = build_windows(with_junction_columns(recording, roadmap), labels, config)
    moved_tracks, moved_roadmap = _rigid(recording.tracks, roadmap, angle_deg, shift)
    moved_recording = with_junction_columns(type(recording)(recording.meta, recording.tracks_meta, moved_tracks), moved_roadmap)
    moved = build_windows(moved_recording, labels, config)
    assert len(original) > 100
    assert set(config.input_names).isdisjoint(FRAME_DEPENDENT_COLUMNS)
    # The raw positions did move: the invariance is the encoding's, not an unmoved copy.
    assert np.abs(moved.features - original.features).max() > 10.0
    np.testing.assert_allclose(config.encode(moved.features), config.encode(original.features), atol=1e-5, rtol=0)
    # The road labels of the moved tracks are the same too (RLA itself is invariant).
    np.testing.assert_array_equal(past_exit(moved_tracks, moved_roadmap), past_exit(recording.tracks, roadmap))


@pytest.mark.parametrize(
    ("feature_set", "along", "across"),
    [
        ("entry", "jEntryAlong", "jEntryAcross"),
        ("traffic", "jEntryAlong", "jEntryAcrossTraffic"),
        ("centred", "jEntryToCentre", "jEntryAcrossLine"),
    ],
)
def test_the_entry_traffic_and_centred_sets_read_the_entry_road_and_which_exits_exist_and_nothing_that_names_a_junction(
    feature_set: str, along: str, across: str
) -> None:
    """``traffic`` is ``entry`` with the offset across the road measured from the traffic's line,
    ``centred`` is ``traffic`` measured from the junction's centre."""
    config = WindowConfig(feature_set=feature_set, encoding=ENCODING_JUNCTION)
    assert config.needs_roadmap
    assert config.input_names == (
        "lonVelocity", "latVelocity", "lonAcceleration", "latAcceleration",
        "jEntryTurn", along, across, "jExitStraight", "jExitLeft", "jExitRight", "dHeadingToLast",
    )  # fmt: skip


def test_every_junction_column_is_finite_on_a_whole_recording(small_dataset_dir) -> None:
    recording = load_recording(small_dataset_dir, 8)
    from intent_core.sample.geometry import T_JUNCTION_102

    columns = junction_columns(recording.tracks, T_JUNCTION_102.roadmap())
    assert list(columns.columns) == list(ALL_JUNCTION_COLUMNS)
    assert np.isfinite(columns.to_numpy()).all()
    assert set(columns["jArms"].unique()) == {3.0}
    # A T-junction: from each arm, two of the three maneuvers have an exit.
    assert (columns[["jExitStraight", "jExitLeft", "jExitRight"]].sum(axis=1) == 2).all()


def test_only_the_wanted_junction_columns_are_computed_and_each_is_the_full_computations(small_dataset_dir) -> None:
    """A model reads a few of the columns: asked for those, the function makes them alone, each the
    same as in the whole set (the traffic lines included), in ALL_JUNCTION_COLUMNS order."""
    from intent_core.model.junction import model_junction_columns

    recording = load_recording(small_dataset_dir, 7)
    roadmap = CROSSING_101.roadmap()
    everything = junction_columns(recording.tracks, roadmap)
    for wanted in (("jEntryAcrossLine", "jEntryTurn"), ("jExitLeftTurn",), ("jEntryAcrossTraffic", "jCentreLat", "jArms")):
        some = junction_columns(recording.tracks, roadmap, columns=wanted)
        assert list(some.columns) == [name for name in ALL_JUNCTION_COLUMNS if name in wanted]
        pd.testing.assert_frame_equal(some, everything[list(some.columns)])
    assert model_junction_columns(("xCenter", "jExitRight", "jEntryTurn")) == ("jEntryTurn", "jExitRight")
    with pytest.raises(ValueError, match="Unknown junction column jNowhere"):
        junction_columns(recording.tracks, roadmap, columns=("jNowhere",))
