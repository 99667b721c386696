"""The playback scene: the agents at a frame, with their roads, classes and exclusions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from intent_core.data import load_recording
from intent_core.playback import PlaybackScene


@pytest.fixture(scope="module")
def scene(small_dataset_dir: Path) -> PlaybackScene:
    return PlaybackScene(load_recording(small_dataset_dir, 7, use_cache=False))


def test_agents_at_a_frame_match_the_tracks(scene: PlaybackScene) -> None:
    tracks = scene.recording.tracks
    agents = scene.agents_at(300)
    expected = tracks[tracks["frame"] == 300].sort_values("trackId")
    order = np.argsort(agents.track_id)
    np.testing.assert_array_equal(agents.track_id[order], expected["trackId"].to_numpy())
    np.testing.assert_allclose(agents.x_m[order], expected["xCenter"].to_numpy())
    assert set(agents.road) == {"unknown"}, "no roadmap given"
    assert len(scene.agents_at(10**9)) == len(scene.agents_at(scene.num_frames - 1))


def test_a_labelled_scene_gives_each_agent_its_row_road_and_its_track_class_and_exclusion(small_dataset_dir: Path) -> None:
    recording = load_recording(small_dataset_dir, 7, use_cache=False)
    tracks = recording.tracks
    names = np.array(["north", "south", "unknown"])
    roads = pd.Series(pd.Categorical(names[tracks["trackId"].to_numpy() % 3]))
    frame = int(tracks["frame"].median())
    rows = tracks.index[tracks["frame"] == frame].to_numpy()
    excluded = pd.Series({int(tracks.loc[rows[-1], "trackId"]): "too short"})
    scene = PlaybackScene(recording, roads=roads, excluded=excluded)
    agents = scene.agents_at(frame)
    by_track = dict(zip(tracks.loc[rows, "trackId"], names[tracks.loc[rows, "trackId"].to_numpy() % 3], strict=True))
    assert len(agents) == len(rows) > 1
    assert [by_track[t] for t in agents.track_id] == list(agents.road)
    classes = recording.tracks_meta.set_index("trackId")["class"]
    assert list(agents.agent_class) == [classes[t] for t in agents.track_id]
    assert list(agents.excluded) == ["too short" if t == excluded.index[0] else "" for t in agents.track_id]
    np.testing.assert_array_equal(scene.road_of_rows(rows), names[tracks.loc[rows, "trackId"].to_numpy() % 3])
    with_gap = PlaybackScene(recording, roads=np.where(np.arange(len(tracks)) == rows[0], None, "north"))
    assert with_gap.road_of_rows(rows[:2]).tolist() == ["unknown", "north"]
