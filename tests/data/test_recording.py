"""The metre-to-pixel mapping of DESIGN.md."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from intent_core.data import background_px_to_meters, load_recording, meters_to_background_px
from intent_core.sample.render import ASPHALT_RGB, GRASS_RGB, TREE_RGB


def test_pixel_mapping_matches_design_formula() -> None:
    # u = x / (orthoPxToMeter * 12), v = -y / (orthoPxToMeter * 12); 0.00814 * 12 = 0.09768 m/px
    m_per_px = 0.00814 * 12
    u, v = meters_to_background_px(np.array([0.0, 9.768, 48.84]), np.array([0.0, -9.768, -19.536]), m_per_px)
    np.testing.assert_allclose(u, [0.0, 100.0, 500.0])
    np.testing.assert_allclose(v, [0.0, 100.0, 200.0])
    x, y = background_px_to_meters(u, v, m_per_px)
    np.testing.assert_allclose(x, [0.0, 9.768, 48.84])
    np.testing.assert_allclose(y, [0.0, -9.768, -19.536])


def test_the_ind_adapter_sets_the_background_scale(sample_dir: Path) -> None:
    recording = load_recording(sample_dir, 1, use_cache=False)
    assert recording.meta.background_scale_down == 12.0
    assert recording.meta.background_m_per_px == pytest.approx(recording.meta.ortho_px_to_meter * 12)


def test_moving_cars_are_drawn_on_asphalt(sample_dir: Path) -> None:
    """The mapping puts the sample's cars on the road of its background image."""
    recording = load_recording(sample_dir, 1, use_cache=False)
    image = recording.background_image
    assert image is not None
    tracks = recording.tracks.merge(recording.tracks_meta[["trackId", "class"]], on="trackId")
    speed = np.hypot(tracks["xVelocity"], tracks["yVelocity"])
    cars = tracks[(tracks["class"] == "car") & (speed > 3.0)]
    u, v = recording.to_background_px(cars["xCenter"].to_numpy(), cars["yCenter"].to_numpy())
    inside = (u >= 0) & (u < image.shape[1]) & (v >= 0) & (v < image.shape[0])
    assert inside.mean() > 0.99
    pixels = image[v[inside].astype(int), u[inside].astype(int)].astype(int)

    def near(rgb: tuple[int, int, int]) -> np.ndarray:
        return np.abs(pixels - np.array(rgb)).max(axis=1) <= 12

    assert near(ASPHALT_RGB).mean() > 0.9
    assert (near(GRASS_RGB) | near(TREE_RGB)).mean() == pytest.approx(0.0, abs=0.002)
