"""The Playback and Review figures: track series, heading axis, probability timeline."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from intent_core.data import load_recording
from intent_core.playback import PlaybackScene
from ui.figures import heading_axis_range, probability_timeline_figure, track_series_figure


@pytest.fixture(scope="module")
def scene(small_dataset_dir: Path) -> PlaybackScene:
    return PlaybackScene(load_recording(small_dataset_dir, 7, use_cache=False))


def test_track_series_figure_marks_event_and_frame(scene: PlaybackScene) -> None:
    series = pd.DataFrame({"frame": [0, 1, 2], "speed": [1.0, 2.0, 3.0], "heading": [10.0, 11.0, 12.0], "road": ["a", "a|b", "b"]})
    figure = track_series_figure(series, frame=1, event_frame=2, frame_rate_hz=25.0)
    assert [shape["x0"] for shape in figure["layout"]["shapes"]] == [0.04, 0.08]
    assert [a["text"] for a in figure["layout"]["annotations"]] == ["a", "a|b", "b"]


def test_heading_axis_is_whole_degrees_and_at_least_twenty_wide() -> None:
    assert heading_axis_range(np.array([291.995, 292.004, 292.0])) == [281.0, 302.0]
    assert heading_axis_range(np.array([10.2, 80.7])) == [10.0, 81.0]
    assert heading_axis_range(np.array([np.nan])) is None
    figure = track_series_figure(
        pd.DataFrame({"frame": [0, 1], "speed": [1.0, 1.0], "heading": [291.995, 292.004], "road": ["a", "a"]}),
        frame=0,
        event_frame=None,
        frame_rate_hz=25.0,
    )
    assert figure["layout"]["yaxis2"]["tickformat"] == ".0f" and figure["layout"]["yaxis2"]["range"] == [281.0, 302.0]


def test_probability_timeline_shades_after_the_event_and_marks_the_last_scored_window() -> None:
    timeline = pd.DataFrame({"frame": [0, 50, 100, 150], "p_straight": 0.2, "p_left": 0.5, "p_right": 0.3})
    figure = probability_timeline_figure(timeline, frame=50, event_frame=100, truth="left", frame_rate_hz=25.0, last_counted_frame=50)
    shaded = [shape for shape in figure["layout"]["shapes"] if shape["type"] == "rect"]
    assert len(shaded) == 1 and (shaded[0]["x0"], shaded[0]["x1"]) == (4.0, 6.0)
    lines = {(shape["x0"], shape["line"]["color"]) for shape in figure["layout"]["shapes"] if shape["type"] == "line"}
    assert lines == {(2.0, "#111111"), (4.0, "#d00000"), (2.0, "#555555")}
    plain = probability_timeline_figure(timeline, frame=50, event_frame=None, truth=None, frame_rate_hz=25.0)
    assert all(shape["type"] == "line" for shape in plain["layout"]["shapes"])
