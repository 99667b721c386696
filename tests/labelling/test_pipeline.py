"""The whole labelling step on the bundled sample and through the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from intent_core.constants import MANEUVERS
from intent_core.data import load_recording
from intent_core.errors import DataFormatError
from intent_core.labelling import LABEL_COLUMNS, label_recording, read_labels_csv, write_labels_csv
from intent_core.labelling.pipeline import RoadmapMismatchError
from intent_core.roadmap import Roadmap, roadmap_filename
from intent_core.sample import load_truth
from intent_core.sample.geometry import SAMPLE_LOCATIONS
from intent_core.workspace import REPO_ROOT

REQUIRED_ACCURACY = 0.99


@pytest.fixture(scope="module")
def labelled_sample(sample_dir: Path) -> list[tuple[object, pd.DataFrame]]:
    results = []
    for recording_id in range(1, 7):
        recording = load_recording(sample_dir, recording_id, use_cache=False)
        roadmap = Roadmap.load(sample_dir / roadmap_filename(recording.location_id))
        result = label_recording(recording, roadmap)
        truth = load_truth(sample_dir, recording_id)
        results.append((result, result.labels.merge(truth, on=["recordingId", "trackId"], suffixes=("", "_true"))))
    return results


def test_moving_vehicles_crossing_the_junction_get_the_true_maneuver(labelled_sample) -> None:
    merged = pd.concat([m for _, m in labelled_sample])
    crossing = merged[merged["class_true"].isin(["car", "truck_bus"]) & (merged["parked"] == 0) & (merged["crossesJunction"] == 1)]
    confusion = pd.crosstab(crossing["maneuver_true"], crossing["maneuver"], rownames=["true"], colnames=["labelled"])
    print(f"\nRLA+GTL on the bundled sample, {len(crossing)} crossing vehicles:\n{confusion}")
    accuracy = float((crossing["maneuver"] == crossing["maneuver_true"]).mean())
    assert len(crossing) > 200
    assert set(crossing["maneuver_true"]) == {"straight", "left", "right"}
    assert accuracy >= REQUIRED_ACCURACY, f"accuracy {accuracy:.4f}\n{confusion}"


def test_vfa_matches_the_generator(labelled_sample) -> None:
    merged = pd.concat([m for _, m in labelled_sample])
    assert (merged.loc[merged["parked"] == 1, "excluded"] == "stationary").all()
    assert (merged.loc[merged["class"] == "pedestrian", "excluded"] == "pedestrian").all()
    assert (merged.loc[merged["class"] == "bicycle", "excluded"] == "bicycle").all()
    long_waits = merged[(merged["maxWaitS"] >= 25) & (merged["parked"] == 0)]
    assert len(long_waits) >= 6 and (long_waits["excluded"] == "").all(), "waiting 30 s at the line is not parking"
    excluded = merged[merged["excluded"] != ""]
    assert (excluded["maneuver"] == "").all() and excluded["eventFrame"].isna().all()


def test_event_frame_is_the_road_transition(labelled_sample) -> None:
    """At the event frame the vehicle has just cleared the junction onto its exit lane."""
    for result, merged in labelled_sample:
        location = next(loc for loc in SAMPLE_LOCATIONS if loc.location_id == result.recording.location_id)
        crossing = merged[(merged["crossesJunction"] == 1) & (merged["excluded"] == "")]
        rows = result.recording.tracks.set_index(["trackId", "frame"])
        keys = list(zip(crossing["trackId"], crossing["eventFrame"].astype(int), strict=True))
        at_event = rows.loc[keys]
        distance = np.hypot(at_event["xCenter"] - location.center[0], at_event["yCenter"] - location.center[1])
        assert distance.max() < location.junction_radius_m + 6.0
        exit_heading = np.array([location.outbound_heading_deg(location.arms[location.arm_index(arm)]) for arm in crossing["exitArm"]])
        turn_left = (at_event["heading"].to_numpy() - exit_heading + 180.0) % 360.0 - 180.0
        assert np.abs(turn_left).max() <= 35.0
        # The frame before the event is not yet uniquely on the exit road.
        before = result.frames.set_index(["trackId", "frame"]).loc[[(t, f - 1) for t, f in keys], "road"]
        assert (before.to_numpy() != crossing["exitRoad"].to_numpy()).all()


def test_labels_follow_the_contract(labelled_sample) -> None:
    result, _ = labelled_sample[0]
    labels = result.labels
    assert tuple(labels.columns) == (*LABEL_COLUMNS, "dataset", "recordingName")
    assert (labels["dataset"] == "ind").all() and (labels["recordingName"] == f"{result.recording.recording_id:02d}").all()
    assert (labels["status"] == "auto").all()
    assert (labels[["annotator", "updatedAt", "note"]] == "").all().all()
    kept = labels[labels["excluded"] == ""]
    assert set(kept["maneuver"]) <= set(MANEUVERS)
    assert (kept["maneuver"] == kept["autoManeuver"]).all()
    frames = result.frames
    assert len(frames) == len(result.recording.tracks)
    assert list(frames.columns[-4:]) == ["road", "maneuver", "eventFrame", "excluded"]
    assert frames["road"].str.contains("|", regex=False).any(), "the sample has overlapping roads"


def test_labels_csv_round_trip(labelled_sample, tmp_path: Path) -> None:
    result, _ = labelled_sample[0]
    path = tmp_path / "labels.csv"
    write_labels_csv(result.labels, path)
    again = read_labels_csv(path)
    pd.testing.assert_frame_equal(again, result.labels, check_dtype=False)
    assert again["eventFrame"].dtype == "Int64"


@pytest.mark.parametrize(
    ("column", "value", "expected"),
    [("maneuver", "sideways", "one of straight"), ("status", "done", "one of auto"), ("eventFrame", "1.5", "integer frame")],
)
def test_labels_csv_rejects_bad_values(labelled_sample, tmp_path: Path, column: str, value: str, expected: str) -> None:
    result, _ = labelled_sample[0]
    labels = result.labels.copy()
    labels[column] = labels[column].astype(object)
    labels.loc[3, column] = value
    path = tmp_path / "labels.csv"
    write_labels_csv(labels, path)
    with pytest.raises(DataFormatError, match=rf"column '{column}', line 5: expected .*{expected}"):
        read_labels_csv(path)


def test_roadmap_of_another_location_is_refused(sample_dir: Path) -> None:
    recording = load_recording(sample_dir, 4, use_cache=False)
    with pytest.raises(RoadmapMismatchError, match="location 101, but recording 04 is at location 102"):
        label_recording(recording, Roadmap.load(sample_dir / roadmap_filename(101)))


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "intent_core", *args], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)


def test_cli_label_writes_labels_and_frames(small_dataset_dir: Path, tmp_path: Path) -> None:
    out, frames_out = tmp_path / "labels.csv", tmp_path / "frames.csv"
    result = _cli(
        "label",
        "--data",
        str(small_dataset_dir),
        "--recording",
        "7",
        "--roadmap",
        str(small_dataset_dir / roadmap_filename(101)),
        "--out",
        str(out),
        "--frames-out",
        str(frames_out),
    )
    assert result.returncode == 0, result.stderr
    assert "recording 07 (location 101" in result.stdout
    labels = read_labels_csv(out)
    raw_tracks = pd.read_csv(small_dataset_dir / "07_tracks.csv")
    frames = pd.read_csv(frames_out, keep_default_na=False)
    assert len(frames) == len(raw_tracks)
    assert set(labels["trackId"]) == set(raw_tracks["trackId"])
    by_track = frames.groupby("trackId")["maneuver"].first()
    assert (by_track.reindex(labels["trackId"]).to_numpy() == labels["maneuver"].to_numpy()).all()


def _write_roadmap(tmp_path: Path, mutate) -> Path:
    data = json.loads((REPO_ROOT / "data" / "sample" / roadmap_filename(101)).read_text())
    mutate(data)
    path = tmp_path / "broken.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    ("mutate", "expected"),
    [
        (lambda d: d["roads"][0].update(polygon=[[0, 0], [1, 1]]), "road 'N_in': polygon has 2 points"),
        (lambda d: d["roads"][1].update(heading=[10, 361]), "road 'N_out': heading 361"),
        (lambda d: d["transitions"].append({"from": "N_in", "to": "Q_out", "maneuver": "left"}), "unknown road 'Q_out'"),
    ],
)
def test_cli_label_bad_roadmap_is_one_clear_line(small_dataset_dir: Path, tmp_path: Path, mutate, expected: str) -> None:
    roadmap = _write_roadmap(tmp_path, mutate)
    out = tmp_path / "labels.csv"
    result = _cli("label", "--data", str(small_dataset_dir), "--recording", "7", "--roadmap", str(roadmap), "--out", str(out))
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    assert result.stderr.count("\n") == 1 and expected in result.stderr
    assert not out.exists()


def test_recording_without_vehicles_gives_an_empty_valid_labels_csv(recording_copy: Path, tmp_path: Path) -> None:
    """Only pedestrians left: every track is excluded, no maneuver; no tracks at all: header only."""
    tracks = pd.read_csv(recording_copy / "07_tracks.csv")
    meta = pd.read_csv(recording_copy / "07_tracksMeta.csv")
    pedestrians = meta.loc[meta["class"] == "pedestrian", "trackId"]
    meta[meta["trackId"].isin(pedestrians)].to_csv(recording_copy / "07_tracksMeta.csv", index=False)
    tracks[tracks["trackId"].isin(pedestrians)].to_csv(recording_copy / "07_tracks.csv", index=False)
    roadmap = str(REPO_ROOT / "data" / "sample" / roadmap_filename(101))
    out = tmp_path / "labels.csv"
    result = _cli("label", "--data", str(recording_copy), "--recording", "7", "--roadmap", roadmap, "--out", str(out))
    assert result.returncode == 0, result.stderr
    labels = read_labels_csv(out)
    assert len(labels) == len(pedestrians) and (labels["excluded"] == "pedestrian").all()

    (recording_copy / "07_tracksMeta.csv").write_text(",".join(meta.columns) + "\n")
    (recording_copy / "07_tracks.csv").write_text(",".join(tracks.columns) + "\n")
    result = _cli("label", "--data", str(recording_copy), "--recording", "7", "--roadmap", roadmap, "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert out.read_text().strip() == ",".join((*LABEL_COLUMNS, "dataset", "recordingName"))
    assert read_labels_csv(out).empty
