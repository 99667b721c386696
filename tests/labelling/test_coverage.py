"""Coverage and comparison for the road editor, and a roadmap built from nothing the way an
annotator builds it (lasso outlines plus one-click heading suggestions)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from intent_core.data import load_recording
from intent_core.labelling import label_recording, suggest_for_polygon
from intent_core.labelling.coverage import agreement, changed_tracks, coverage
from intent_core.roadmap import Roadmap, roadmap_filename
from ui.roads import lasso_to_polygon

NO_ROAD_TOLERANCE = 0.01
"""Suggested ranges may leave at most one point more of the moving rows on no road than the shipped ones."""


def _hand_drawn(polygon: tuple[tuple[float, float], ...], rng: np.random.Generator) -> tuple[list[float], list[float]]:
    """A wobbly lasso around a polygon, as a mouse would draw it."""
    corners = np.array((*polygon, polygon[0]))
    points = np.concatenate([np.linspace(a, b, 25, endpoint=False) for a, b in itertools.pairwise(corners)])
    points += rng.normal(0.0, 0.25, points.shape)
    return points[:, 0].tolist(), points[:, 1].tolist()


@pytest.mark.parametrize(("recording_id", "location_id"), [(4, 102), (1, 101)])
def test_a_roadmap_drawn_from_nothing_matches_the_shipped_labels(sample_dir: Path, recording_id: int, location_id: int) -> None:
    """Lasso each shipped road by hand and take "Use suggested range" as it is: the labels agree with
    the shipped roadmap's, and no more than one point more of the moving rows is on no road."""
    recording = load_recording(sample_dir, recording_id, use_cache=False)
    shipped = Roadmap.load(sample_dir / roadmap_filename(location_id))
    rng = np.random.default_rng(recording_id)
    drawn = Roadmap.empty(location_id)
    for road in shipped.roads:
        polygon = lasso_to_polygon(*_hand_drawn(road.polygon, rng))
        suggestion = suggest_for_polygon(polygon, recording.tracks, recording.tracks_meta)[0]
        assert suggestion.covered >= 0.99 and suggestion.heading.width_deg >= 40.0
        drawn = drawn.with_road(road.id, polygon, suggestion.heading)
    reference = label_recording(recording, shipped)
    candidate = label_recording(recording, drawn)
    assert agreement(reference.labels, candidate.labels) >= 0.98
    shipped_no_road, suggested_no_road = coverage(reference).unknown_row_share, coverage(candidate).unknown_row_share
    assert suggested_no_road <= shipped_no_road + NO_ROAD_TOLERANCE, (
        f"no road: shipped {shipped_no_road:.2%}, suggested {suggested_no_road:.2%}"
    )


def test_coverage_and_changes(sample_dir: Path) -> None:
    recording = load_recording(sample_dir, 4, use_cache=False)
    shipped = Roadmap.load(sample_dir / roadmap_filename(102))
    full = label_recording(recording, shipped)
    report = coverage(full)
    assert report.unknown_row_share < 0.1 and sum(report.maneuver_counts.values()) > 30
    partial = Roadmap(location_id=102, roads=[r for r in shipped.roads if not r.id.startswith("C_")])
    reduced = label_recording(recording, partial)
    worse = coverage(reduced)
    assert worse.unknown_row_share > report.unknown_row_share
    assert len(worse.without_exit) > len(report.without_exit)
    changes = changed_tracks(full.labels, reduced.labels)
    assert len(changes) > 5 and (changes["maneuver_saved"] != changes["maneuver_now"]).any()
    # Exactly the tracks whose maneuver or event frame differs, by hand.
    before = {row.trackId: (row.maneuver, row.eventFrame) for row in full.labels.itertuples()}
    after = {row.trackId: (row.maneuver, row.eventFrame) for row in reduced.labels.itertuples()}
    frame = lambda value: -1 if pd.isna(value) else int(value)  # noqa: E731
    assert sorted(changes["trackId"]) == sorted(
        t for t in before if before[t][0] != after[t][0] or frame(before[t][1]) != frame(after[t][1])
    )
    # A kept track without an exit road, or leaving by the road it came in on, has no exit.
    kept = [row for row in reduced.labels.itertuples() if row.excluded == ""]
    no_exit = [row.trackId for row in kept if row.exitRoad == "" or row.exitRoad == row.entryRoad]
    assert worse.without_exit == no_exit
    assert worse.without_entry == [row.trackId for row in kept if row.entryRoad == ""]


def test_unknown_roads_by_categorical_codes_match_the_strings() -> None:
    import pandas as pd

    from intent_core.constants import ROAD_UNKNOWN
    from intent_core.labelling.coverage import is_unknown_road

    values = ["N_in", ROAD_UNKNOWN, "E_out", ROAD_UNKNOWN, "N_in|E_out"]
    expected = np.array([value == ROAD_UNKNOWN for value in values])
    np.testing.assert_array_equal(is_unknown_road(pd.Series(values)), expected)
    np.testing.assert_array_equal(is_unknown_road(pd.Series(values, dtype="category")), expected)
    no_unknown = pd.Series(["N_in", "E_out"], dtype="category")
    assert not is_unknown_road(no_unknown).any()
