"""Heading-range suggestions: shortest 99% cover plus a margin, a minimum width, wrap through 0,
two modes on two-way roads."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from intent_core.data import load_recording
from intent_core.labelling import suggest_for_polygon, suggest_heading_ranges
from intent_core.roadmap import Roadmap, roadmap_filename
from intent_core.sample.geometry import CROSSING_101


def test_single_mode_across_zero() -> None:
    rng = np.random.default_rng(3)
    headings = np.mod(rng.normal(0.0, 5.0, 2000), 360.0)
    # The bare 99% cover, without margin or minimum width: about +-2.576 sigma, through 0.
    (bare,) = suggest_heading_ranges(headings, margin_deg=0.0, min_width_deg=0.0)
    assert bare.heading.lo_deg > 340 and bare.heading.hi_deg < 20, "the range wraps through 0"
    assert bare.heading.width_deg == pytest.approx(2 * 2.576 * 5.0, abs=2.5)
    # At least 99% (ends rounded outwards to whole degrees add a little).
    assert 0.99 <= bare.covered < 0.997 and bare.heading.contains(headings).mean() == bare.covered
    # The suggestion: that cover widened by 10 degrees on both sides, ends rounded outwards.
    (suggestion,) = suggest_heading_ranges(headings)
    assert suggestion.heading.width_deg == pytest.approx(bare.heading.width_deg + 20.0, abs=2.0)
    assert suggestion.covered == 1.0 and suggestion.share == 1.0 and suggestion.samples == 2000
    assert suggestion.heading.lo_deg == int(suggestion.heading.lo_deg) and suggestion.heading.hi_deg == int(suggestion.heading.hi_deg)
    assert suggestion.describe() == f"{suggestion.heading.lo_deg:g}°–{suggestion.heading.hi_deg:g}° · covers 100.0% of 2,000 rows"


def test_a_straight_road_gets_at_least_the_minimum_width() -> None:
    """Vehicles on a straight road head within a degree or two: the range is still 40 degrees."""
    rng = np.random.default_rng(6)
    headings = rng.normal(292.0, 0.4, 1500)
    (suggestion,) = suggest_heading_ranges(headings)
    assert suggestion.heading.width_deg == pytest.approx(40.0, abs=1.0)
    assert suggestion.heading.mid_deg == pytest.approx(292.0, abs=1.0)
    (wider,) = suggest_heading_ranges(headings, min_width_deg=70.0)
    assert wider.heading.width_deg == pytest.approx(70.0, abs=1.0)
    with pytest.raises(ValueError, match="min_width_deg must be in \\[0, 360\\], got 400"):
        suggest_heading_ranges(headings, min_width_deg=400.0)
    with pytest.raises(ValueError, match="margin_deg must be in \\[0, 180\\), got -1"):
        suggest_heading_ranges(headings, margin_deg=-1.0)


def test_two_way_road_gives_two_ranges() -> None:
    rng = np.random.default_rng(4)
    east = rng.normal(30.0, 4.0, 600)
    west = rng.normal(210.0, 4.0, 400)
    first, second = suggest_heading_ranges(np.concatenate([east, west]))
    assert first.heading.mid_deg == pytest.approx(30.0, abs=1.5)
    assert second.heading.mid_deg == pytest.approx(210.0, abs=1.5)
    assert first.share == pytest.approx(0.6) and second.share == pytest.approx(0.4)
    assert first.heading.contains(east).mean() >= 0.99
    assert not first.heading.contains(west).any(), "the two directions' ranges stay apart"


def test_noise_mode_is_dropped_and_empty_input_gives_nothing() -> None:
    rng = np.random.default_rng(5)
    headings = np.concatenate([rng.normal(100.0, 3.0, 980), [250.0] * 20])
    suggestions = suggest_heading_ranges(headings)
    assert len(suggestions) == 1 and suggestions[0].heading.mid_deg == pytest.approx(100.0, abs=1.0)
    assert suggest_heading_ranges(np.array([])) == []
    with pytest.raises(ValueError, match="coverage"):
        suggest_heading_ranges(headings, coverage=1.5)


def test_suggestion_for_a_sample_arm_matches_its_lanes(sample_dir: Path) -> None:
    """A polygon over both lanes of an arm yields the inbound and the outbound lane headings."""
    recording = load_recording(sample_dir, 1, use_cache=False)
    roadmap = Roadmap.load(sample_dir / roadmap_filename(101))
    inbound, outbound = roadmap.road("E_in"), roadmap.road("E_out")
    arm = CROSSING_101.arms[CROSSING_101.arm_index("E")]
    near, far = CROSSING_101.stop_line_m + 2.0, CROSSING_101.arm_length_m(arm)
    # Both lanes of the arm, from just outside the junction to the edge of the view.
    both_lanes = [
        tuple(CROSSING_101.lane_point(arm, d, inbound_side, lateral))
        for d, inbound_side, lateral in ((near, True, 2.0), (far, True, 2.0), (far, False, 2.0), (near, False, 2.0))
    ]
    suggestions = suggest_for_polygon(both_lanes, recording.tracks, recording.tracks_meta)
    assert len(suggestions) == 2
    mids = sorted(s.heading.mid_deg for s in suggestions)
    expected = sorted([inbound.heading.mid_deg, outbound.heading.mid_deg])
    np.testing.assert_allclose(mids, expected, atol=3.0)
    assert all(40.0 <= s.heading.width_deg <= 2 * 35 for s in suggestions), "between the minimum and the shipped width"
    assert all(s.covered >= 0.99 for s in suggestions)


def test_a_range_just_short_of_the_circle_is_the_full_circle() -> None:
    """A region in the middle of the junction: widened to just under 360 degrees and rounded
    outwards, the range must not wrap to a range of nothing (it read 115°-115°, covering 0%)."""
    rng = np.random.default_rng(9)
    headings = np.mod(115.4 + rng.uniform(0.0, 340.0, 3000), 360.0)
    (bare,) = suggest_heading_ranges(headings, margin_deg=0.0, min_width_deg=0.0, min_gap_deg=30.0)
    # A margin that brings the range to 359.6 degrees, before rounding.
    unrounded_width = float(np.ptp(np.sort(np.mod(headings - 115.4, 360.0))[15:-15]))
    margin = (359.6 - unrounded_width) / 2
    (suggestion,) = suggest_heading_ranges(headings, margin_deg=margin, min_gap_deg=30.0)
    assert suggestion.covered == 1.0, suggestion
    assert (suggestion.heading.lo_deg, suggestion.heading.hi_deg) == (0.0, 360.0)
    assert bare.covered >= 0.99
    # A margin past the whole circle is the whole circle, from 0.
    (wide,) = suggest_heading_ranges(headings, margin_deg=179.0, min_gap_deg=30.0)
    assert (wide.heading.lo_deg, wide.heading.hi_deg) == (0.0, 360.0)


def test_a_mode_across_the_seam_stays_whole_when_another_gap_is_almost_as_wide() -> None:
    # Gaps: 0.5 -> 160 is 159.5 degrees (the widest), 200 -> 340 is 140 and 359 -> 360.5 is 1.5. The
    # circle is cut in the widest gap, so 340..359 and 0.5 form one mode of 21 headings.
    seam = [*range(340, 360), 0.5]
    other = list(range(160, 201, 2))
    suggestions = suggest_heading_ranges(np.array([*seam, *other], dtype=float))
    assert sorted(s.samples for s in suggestions) == [21, 21]
    across = next(s for s in suggestions if s.heading.contains(np.array([350.0]))[0])
    assert across.samples == len(seam) and across.heading.contains(np.array([0.5]))[0]
