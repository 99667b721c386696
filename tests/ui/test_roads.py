"""Road editor helpers: lasso paths cleaned into polygons, and the region forms' keys."""

from __future__ import annotations

import numpy as np
import pytest

from ui.roads import lasso_to_polygon, region_form_key


def _shoelace_area(polygon: list[list[float]]) -> float:
    x, y = np.array(polygon, dtype=float).T
    return abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))) / 2


def test_lasso_paths_become_valid_simple_polygons() -> None:
    import math

    xs = [10 + 5 * math.cos(2 * math.pi * k / 400) for k in range(400)]
    ys = [-10 + 5 * math.sin(2 * math.pi * k / 400) for k in range(400)]
    polygon = lasso_to_polygon(xs, ys)
    assert 3 <= len(polygon) <= 40
    assert _shoelace_area(polygon) == pytest.approx(math.pi * 5**2, rel=0.05), "the simplified circle keeps its area"
    assert np.mean(polygon, axis=0) == pytest.approx([10, -10], abs=0.1)
    # A lasso that crosses itself at the origin: a small lobe (area 16) right, a large one (100) left.
    figure_eight = lasso_to_polygon([0, 4, 4, 0, -10, -10], [0, 4, -4, 0, 10, -10])
    assert _shoelace_area(figure_eight) == pytest.approx(100.0), "the larger loop is kept"
    assert max(x for x, _ in figure_eight) <= 0.0
    with pytest.raises(ValueError, match="at least 3 points"):
        lasso_to_polygon([0, 1], [0, 1])
    with pytest.raises(ValueError, match="encloses no area"):
        lasso_to_polygon([0, 1, 2], [0, 1, 2])


def test_a_region_form_key_changes_with_the_working_roadmaps_version() -> None:
    assert region_form_key("N_in", 0) != region_form_key("N_in", 1) != region_form_key("S_in", 1)
    assert region_form_key("N_in", 3) == region_form_key("N_in", 3)
