"""Pure UI helpers: playback state, scene arrays, figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import shapely

from intent_core.data import load_recording
from intent_core.playback import PlaybackScene
from ui.figures import heading_axis_range, probability_timeline_figure, track_series_figure
from ui.playback_state import PlaybackState, jump_to_time


def test_jump_to_a_time_pauses_on_a_frame_inside_the_recording() -> None:
    assert jump_to_time(PlaybackState(playing=True), 12.5, 25.0, 1000) == PlaybackState(frame=312, playing=False)
    assert jump_to_time(PlaybackState(), 99.0, 25.0, 1000).frame == 999
    assert jump_to_time(PlaybackState(), -3.0, 25.0, 1000).frame == 0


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


def test_epoch_ticks_are_whole_numbers() -> None:
    from ui.model_views import epoch_tick_step, history_figure

    assert [epoch_tick_step(n) for n in (1, 5, 10, 11, 50)] == [1, 1, 1, 2, 5]
    figure = history_figure([{"epoch": 1, "train_loss": 1.0}, {"epoch": 2, "train_loss": 0.8}])
    assert figure["layout"]["xaxis"]["tickformat"] == "d" and figure["layout"]["xaxis"]["dtick"] == 1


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
    ours, published = paper_layout_tables(results, "2")
    assert ours.loc["Trees baseline accuracy", "base model"] == pytest.approx(0.7)
    # The paper gives tanh in words only: a number the table shows as "–", never None (#29).
    assert published["tanh"].isna().all() and published["tanh"].dtype == float
    assert published.loc["Test Accuracy", "base model"] == pytest.approx(0.9151)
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


def test_annotator_names_from_the_url_are_cleaned() -> None:
    from ui.state import MAX_ANNOTATOR_CHARS, clean_annotator

    assert clean_annotator("  Ann Smith ") == "Ann Smith"
    assert clean_annotator("bob\x00\n") == "bob"
    assert clean_annotator(["a", "b"]) == "" and clean_annotator(None) == ""
    assert len(clean_annotator("x" * 500)) == MAX_ANNOTATOR_CHARS


def test_escape_markdown_leaves_no_markup() -> None:
    from ui.state import escape_markdown

    assert escape_markdown("![x](http://h/x.png)") == "\\!\\[x\\]\\(http://h/x\\.png\\)"
    assert escape_markdown("**bold** `code` <b>") == "\\*\\*bold\\*\\* \\`code\\` \\<b\\>"
    assert escape_markdown("ana") == "ana" and escape_markdown(7) == "7"
    # #32: what reorders or hides text is shown, not obeyed (RTL override, zero-width space, BEL).
    assert escape_markdown("ana\u202egnp.exe") == "ana⟨U+202E⟩gnp\\.exe"
    assert escape_markdown("a\u200bb\x07") == "a⟨U+200B⟩b⟨U+0007⟩"
    assert escape_markdown("two\nlines\tand a tab") == "two\nlines\tand a tab"
    assert escape_markdown("Zoë 李") == "Zoë 李", "letters of every script stay as they are"


def test_names_and_errors_from_files_show_as_text_on_the_pages(tmp_path, monkeypatch) -> None:
    """#32: a job name, a results.csv error cell and a known annotator rendered as Markdown, so
    ``![](http://host/x.png)`` made every later visitor's browser fetch it."""
    import pandas as pd

    from intent_core.store import LabelStore
    from tests.test_app_promises import _page
    from ui.state import escape_markdown

    beacon = "![](http://host/x.png)"
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    store = LabelStore(tmp_path / "ws" / "labels.sqlite")
    app = _page("pages/review.py")
    app.sidebar.text_input(key="annotator").set_value("ana").run()
    store.decide(
        1,
        int(store.table(1)["track_id"].iloc[0]),
        expected_version=store.table(1)["version"].iloc[0],
        annotator="evil\u202e" + beacon,
        status="accepted",
    )
    app.sidebar.text_input(key="annotator").set_value("bo").run()
    pills = app.sidebar.get("button_group")
    assert pills, "the known annotators are offered"
    shown = pills[0].proto.options if hasattr(pills[0].proto, "options") else []
    labels = [option.content for option in shown]
    assert escape_markdown("evil\u202e" + beacon) in labels and beacon not in labels, labels

    results = tmp_path / "results"
    results.mkdir()
    pd.DataFrame([{"variant": "base", "seed": 0, "test_accuracy": None, "error": beacon}]).to_csv(results / "results.csv", index=False)
    models = _page("pages/models.py")
    models.text_input(key="ablation_folder_typed").set_value(str(results)).run()
    warnings = [w.value for w in models.warning if "failed and are left out" in w.value]
    assert warnings and escape_markdown(beacon) in warnings[0] and beacon not in warnings[0], warnings


def test_playback_address_is_checked_and_written_back() -> None:
    from ui.state import playback_from_url, playback_url

    models = {"intent-base": "/m/intent-base"}
    asked = {"frame": "312", "track": "3", "model": "intent-base"}
    assert playback_from_url(asked, 3750, {1, 3}, models) == {"frame": 312, "track": 3, "model": "/m/intent-base"}
    assert playback_from_url({"frame": "3750", "track": "-3", "model": "x"}, 3750, {3}, models) == {}
    assert playback_from_url({"model": "none"}, 10, set(), models) == {"model": "none"}
    assert playback_url("01", 312, 3, "/m/intent-base") == {"recording": "01", "frame": "312", "track": "3", "model": "intent-base"}
    assert playback_url("01", None, None, None) == {"recording": "01"}
