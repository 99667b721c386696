"""The Roads page map: region labels."""

from __future__ import annotations

import numpy as np
import pytest
import shapely


def test_a_shared_polygon_gets_one_label() -> None:
    from ui.road_figures import region_labels

    square = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]
    other = [[20.0, 0.0], [30.0, 0.0], [30.0, 10.0], [20.0, 10.0]]
    roads = [{"id": "N_in", "polygon": square}, {"id": "N_out", "polygon": square}, {"id": "E_in", "polygon": other}]
    labels = region_labels(roads)
    assert [text for _, _, text in labels] == ["N in / out", "E_in"]
    assert labels[0][:2] == pytest.approx((5.0, 5.0), abs=2.5)
    mixed = region_labels([{"id": "A", "polygon": square}, {"id": "B_out", "polygon": square}])
    assert [text for _, _, text in mixed] == ["A / B_out"]


def test_labels_of_regions_side_by_side_keep_apart() -> None:
    """An entry and an exit lane side by side (3.5 m strips, 40 m long): their labels go to
    different ends of the strips, not both at the centre where they would print over each other (#29)."""
    from ui.road_figures import region_labels

    inbound = [[0.0, 0.0], [40.0, 0.0], [40.0, 3.5], [0.0, 3.5]]
    outbound = [[0.0, 3.5], [40.0, 3.5], [40.0, 7.0], [0.0, 7.0]]
    (x1, y1, _), (x2, y2, _) = region_labels([{"id": "E_in", "polygon": inbound}, {"id": "E_out", "polygon": outbound}])
    assert shapely.Polygon(inbound).contains(shapely.Point(x1, y1)) and shapely.Polygon(outbound).contains(shapely.Point(x2, y2))
    assert np.hypot(x2 - x1, y2 - y1) >= 15.0
