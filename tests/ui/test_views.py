"""Pure UI helpers: playback state transitions, selection parsing, scene arrays, figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from intent_core.data import load_recording
from intent_core.playback import PlaybackScene, box_outlines, intention_arrows
from ui.figures import map_figure, track_series_figure
from ui.playback_state import PlaybackState, advance, format_time, jump_to_time, step, toggle_play
from ui.selection import clicked_track


def test_advance_follows_the_clock_and_speed() -> None:
    state = PlaybackState(frame=10, playing=True, speed=2.0)
    first = advance(state, 100.0, 25.0, 1000)
    assert first.frame == 10 and first.anchor_s == 100.0
    second = advance(first, 100.2, 25.0, 1000)
    assert second.frame == 20  # 0.2 s * 25 Hz * 2
    # Many short ticks add up to exactly the clock time (no rounding drift).
    ticks = first
    for step_index in range(1, 41):
        ticks = advance(ticks, 100.0 + step_index * 0.077, 25.0, 1000)
    assert ticks.frame == 10 + int(((100.0 + 40 * 0.077) - 100.0) * 25.0 * 2.0)
    end = advance(PlaybackState(frame=995, playing=True, anchor_frame=995, anchor_s=0.0), 0.4, 25.0, 1000)
    assert end.frame == 999 and not end.playing
    assert advance(PlaybackState(frame=5, anchor_frame=1, anchor_s=1.0), 9.0, 25.0, 1000).anchor_frame is None


def test_play_toggle_step_and_jump() -> None:
    at_end = PlaybackState(frame=999)
    assert toggle_play(at_end, 1000) == PlaybackState(frame=0, playing=True)
    assert toggle_play(PlaybackState(frame=5, playing=True), 1000).playing is False
    assert step(PlaybackState(frame=5, playing=True), -25, 1000) == PlaybackState(frame=0)
    assert jump_to_time(PlaybackState(), 12.5, 25.0, 1000).frame == 312
    assert jump_to_time(PlaybackState(), 99.0, 25.0, 1000).frame == 999
    assert format_time(1537, 25.0) == "1:01.48"


@pytest.mark.parametrize(
    ("event", "expected"),
    [
        (None, None),
        ({"selection": {"points": []}}, None),
        ({"selection": {"points": [{"customdata": 7}]}}, 7),
        ({"selection": {"points": [{"curve_number": 1}, {"customdata": [12, "x"]}]}}, 12),
        ({"selection": {"points": [{"customdata": "oops"}]}}, None),
    ],
)
def test_clicked_track(event, expected) -> None:
    assert clicked_track(event) == expected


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


def test_trails_hold_each_tracks_recent_path(scene: PlaybackScene) -> None:
    agents = scene.agents_at(300)
    xs, ys = scene.trails(300, 25, agents.track_id[:2])
    pieces = np.split(xs, np.flatnonzero(np.isnan(xs)))
    assert len(pieces) == 2 and all(len(p[~np.isnan(p)]) == 26 for p in pieces)
    np.testing.assert_array_equal(np.isnan(xs), np.isnan(ys))


def test_box_outlines_are_oriented_rectangles(scene: PlaybackScene) -> None:
    agents = scene.agents_at(300)
    vehicles = agents.subset(~agents.is_vru)
    xs, ys = box_outlines(vehicles)
    assert len(xs) == 6 * len(vehicles)
    corners = np.stack([xs, ys], axis=1).reshape(len(vehicles), 6, 2)
    side = np.linalg.norm(corners[:, 0] - corners[:, 1], axis=1)
    np.testing.assert_allclose(side, vehicles.length_m)
    centre = corners[:, :4].mean(axis=1)
    np.testing.assert_allclose(centre[:, 0], vehicles.x_m, atol=1e-9)
    ax, ay = intention_arrows(vehicles, np.full(len(vehicles), 90.0), length_m=5.0)
    segment = np.stack([ax, ay], axis=1).reshape(len(vehicles), 3, 2)
    np.testing.assert_allclose(np.linalg.norm(segment[:, 1] - segment[:, 0], axis=1), 5.0)


def test_map_figure_carries_ids_for_selection(scene: PlaybackScene) -> None:
    agents = scene.agents_at(300)
    figure = map_figure(scene.recording, agents, background="data:image/jpeg;base64,AAAA", selected_track=int(agents.track_id[0]))
    names = [trace["name"] for trace in figure["data"]]
    assert names[-1] == "agents" and "selected" in names and "car" in names
    assert figure["data"][-1]["customdata"] == [int(t) for t in agents.track_id]
    assert figure["layout"]["yaxis"]["scaleanchor"] == "x"
    assert figure["layout"]["images"][0]["sizex"] == pytest.approx(scene.recording.background_image.shape[1] * 0.00814 * 12)
    import plotly.graph_objects as go

    go.Figure(figure)  # Plotly accepts it as a valid figure


def test_track_series_figure_marks_event_and_frame(scene: PlaybackScene) -> None:
    series = pd.DataFrame({"frame": [0, 1, 2], "speed": [1.0, 2.0, 3.0], "heading": [10.0, 11.0, 12.0], "road": ["a", "a|b", "b"]})
    figure = track_series_figure(series, frame=1, event_frame=2, frame_rate_hz=25.0)
    assert [shape["x0"] for shape in figure["layout"]["shapes"]] == [0.04, 0.08]
    assert [a["text"] for a in figure["layout"]["annotations"]] == ["a", "a|b", "b"]


def _results() -> pd.DataFrame:
    rows = []
    for variant, experiment, accuracy, trees in (("base", "2", 0.5, 0.7), ("best", "ours", 0.75, 0.72), ("tanh", "2", 0.6, 0.71)):
        for seed, shift in ((0, -0.01), (1, 0.01)):
            rows.append({
                "variant": variant, "experiment": experiment, "seed": seed, "test_accuracy": accuracy + shift, "test_macro_f1": accuracy,
                "test_precision": accuracy, "test_recall": accuracy, "test_loss": 1.0, "trees_accuracy": trees + shift,
                "trees_macro_f1": trees, "kinematic_accuracy": 0.3, "majority_accuracy": 0.35, "epochs": 20,
            })  # fmt: skip
    return pd.DataFrame(rows)


def test_ablation_tables_carry_the_baselines_and_best_against_base() -> None:
    from intent_core.experiments.paper_tables import best_against_base_table, paper_layout_tables, results_markdown

    results = _results()
    ours, _ = paper_layout_tables(results, "2")
    assert ours.loc["Trees baseline accuracy", "base model"] == pytest.approx(0.7)
    assert ours.loc["Test Accuracy", "tanh"] == pytest.approx(0.6)
    versus = best_against_base_table(results)
    assert list(versus.index) == ["paper preset", "best preset"]
    assert versus.loc["best preset", "test_accuracy"] == pytest.approx(0.75) and versus.loc[
        "paper preset", "trees_accuracy"
    ] == pytest.approx(0.7)
    assert best_against_base_table(results[results["variant"] != "best"]).empty
    markdown = results_markdown(results, epochs=50, seeds=2)
    assert "| Trees baseline accuracy | 0.7000 ± 0.0141 | 0.7100 ± 0.0141 |" in markdown
    assert "| best preset | 0.7500 ± 0.0141 | 0.7500 | 0.7200 ± 0.0141 | 0.3000 | 20.0000 |" in markdown.replace(" ± 0.0000", "")
