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


def _sample_copy(folder: Path) -> Path:
    import shutil

    from intent_core.workspace import SAMPLE_DATA_DIR

    folder.mkdir()
    for path in SAMPLE_DATA_DIR.glob("01_*"):
        shutil.copy(path, folder / path.name)
    return folder


def test_the_map_background_is_kept_in_the_cache_and_read_back_without_decoding(tmp_path: Path) -> None:
    """A new server finds the JPEG and the image size in the workspace's cache: the same data
    URI and extent as made from the image, and the PNG is not decoded again."""
    import base64
    import io

    from PIL import Image

    from ui.figures import map_background

    data, cache = _sample_copy(tmp_path / "data"), tmp_path / "cache"
    made = map_background(load_recording(data, 1, use_cache=False), cache)
    with Image.open(data / "01_background.png") as image:
        width_px, height_px = image.size
    recording = load_recording(data, 1, use_cache=False)
    x0, y1 = recording.meta.background_origin_m
    m_per_px = recording.meta.background_m_per_px
    assert made.extent_m == pytest.approx((x0, x0 + width_px * m_per_px, y1 - height_px * m_per_px, y1))
    with Image.open(io.BytesIO(base64.b64decode(made.uri.removeprefix("data:image/jpeg;base64,")))) as jpeg:
        assert jpeg.format == "JPEG" and jpeg.size == (width_px, height_px)
    assert len(list((cache / "backgrounds").glob("*.json"))) == 1

    again = map_background(recording, cache)
    assert again == made
    assert "background_image" not in vars(recording), "read back, not decoded"


def test_a_changed_broken_or_unreadable_background_entry_is_made_again(tmp_path: Path) -> None:
    import os

    from ui.figures import map_background

    data, cache = _sample_copy(tmp_path / "data"), tmp_path / "cache"
    first = map_background(load_recording(data, 1, use_cache=False), cache)
    (entry,) = (cache / "backgrounds").glob("*.json")
    entry.write_text("{not json")
    recording = load_recording(data, 1, use_cache=False)
    assert map_background(recording, cache) == first and "background_image" in vars(recording)

    # A new image (another size) at the same path: its own URI and extent.
    from PIL import Image

    Image.new("RGB", (200, 100), (10, 200, 10)).save(data / "01_background.png")
    os.utime(data / "01_background.png", ns=(1, 1))
    changed = map_background(load_recording(data, 1, use_cache=False), cache)
    assert changed.uri != first.uri and changed.extent_m[1] - changed.extent_m[0] < first.extent_m[1] - first.extent_m[0]

    # Pixels that do not decode: no image, the tracks' bounds, the reason said, nothing kept.
    png = (data / "01_background.png").read_bytes()
    (data / "01_background.png").write_bytes(png[: len(png) // 2])
    os.utime(data / "01_background.png", ns=(2, 2))
    recording = load_recording(data, 1, use_cache=False)
    broken = map_background(recording, cache)
    assert broken.uri is None and any("not a readable PNG image" in w for w in recording.warnings)
    tracks = recording.tracks
    assert broken.extent_m[0] == pytest.approx(float(tracks["xCenter"].min()) - 5.0)
    assert map_background(load_recording(data, 1, use_cache=False), cache).uri is None, "not served from a stale entry"
