"""AppTest smoke tests of every page (widgets that AppTest can drive)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest

from intent_core.data.interaction import location_number
from intent_core.workspace import REPO_ROOT
from tests.fakes.app_pages import player_data
from tests.fakes.waiting import wait_until
from ui.roads import region_form_key
from ui.state import escape_markdown

APP = str(REPO_ROOT / "studio.py")


def _app() -> AppTest:
    return AppTest.from_file(APP, default_timeout=120)


MAP_SHOWN_KEY = "pb_map_shown"  # Playback's session state once the browser has drawn its first map
PLAYBACK_STATE_01 = "pb_state_ind:" + str(REPO_ROOT / "data" / "sample") + ":01"


def _track_picker(app: AppTest):
    """Playback's track picker (its key names the selection it shows)."""
    return next(box for box in app.selectbox if box.key.startswith("pb_track_picker:"))


def test_playback_page_opens_on_the_sample_and_jumps() -> None:
    app = _app().run()
    assert not app.exception
    assert app.title[0].value == "Playback"
    data = player_data(app)
    assert data["numFrames"] == 3750 and data["start"] == {"token": 0, "frame": 0, "playing": False, "speed": 1.0}
    assert data["window"]["frames"][0] == 0 and data["window"]["frames"][-1] == 150, "6 s ahead at x1"
    app.number_input(key="pb_jump").set_value(12.5).run()
    assert not app.exception
    assert app.session_state[PLAYBACK_STATE_01].frame == 312
    data = player_data(app)
    assert data["start"]["token"] == 1 and data["start"]["frame"] == 312, "a jump is a new start for the browser"
    assert 312 in data["window"]["frames"] and data["window"]["frames"][0] == 312 - 125, "5 s of trail frames before it"


def test_playback_shows_a_picked_tracks_details() -> None:
    app = _app().run()
    _track_picker(app).set_value(3).run()
    assert not app.exception
    assert any(markdown.value.startswith("**Track 3**") for markdown in app.markdown)


def test_recordings_page_lists_the_sample_and_keeps_the_sidebar() -> None:
    app = _app().run()
    app.sidebar.selectbox(key="recording_key").select("04").run()
    app.switch_page("pages/recordings.py").run()
    assert not app.exception
    assert app.title[0].value == "Recordings"
    table = app.dataframe[0].value
    assert table["recording"].tolist() == ["01", "02", "03", "04", "05", "06"]
    assert set(table["roadmap"]) == {"yes"}
    assert app.sidebar.selectbox(key="recording_key").value == "04", "the chosen recording survives a page switch"


def test_a_missing_folder_is_one_clear_message(tmp_path: Path) -> None:
    app = _app()
    app.session_state["_kept_data_dir"] = str(tmp_path / "missing")
    app.run()
    assert not app.exception
    assert any("does not exist" in error.value for error in app.error)
    assert any("No recording to play" in info.value for info in app.info)


def test_a_data_folder_path_too_long_to_look_at_is_one_sentence(tmp_path: Path, capsys) -> None:
    """#32: a 5,000-character data folder gave an OSError traceback in the sidebar."""
    from intent_core.cli import main

    folder = str(tmp_path / ("x" * 5000))
    app = _app()
    app.session_state["_kept_data_dir"] = folder
    app.run()
    assert not app.exception
    assert any(
        escape_markdown("cannot be read (File name too long): expected the path of a folder of recordings.") in e.value for e in app.error
    )
    assert main(["validate", folder]) == 1
    assert "cannot be read (File name too long)" in capsys.readouterr().err


def test_a_folder_without_roadmap_still_plays(small_dataset_dir: Path, tmp_path: Path) -> None:
    folder = tmp_path / "no_roadmap"
    folder.mkdir()
    for path in small_dataset_dir.glob("07_*"):
        (folder / path.name).write_bytes(path.read_bytes())
    app = _app()
    app.session_state["_kept_data_dir"] = str(folder)
    app.run()
    assert not app.exception
    assert any("No roadmap for location 101" in warning.value for warning in app.warning)
    assert player_data(app)["numFrames"] == 750


@pytest.mark.slow
def test_models_page_trains_a_tiny_model_and_lists_it(tmp_path: Path, monkeypatch) -> None:

    from intent_core.jobs import JobManager

    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = _app().run()
    app.switch_page("pages/models.py").run()
    assert not app.exception
    assert [tab.label for tab in app.tabs] == ["Train", "Evaluate", "Ablation", "Saved models"]
    app.text_input(key="train_name").set_value("apptest-tiny")
    # By key: two forms on the page have an "Epochs" field.
    app.number_input(key="train_epochs").set_value(1)
    app.number_input(key="train_layers").set_value(1)
    app.number_input(key="train_units").set_value(8)
    app.button(key="train_submit").click().run()
    assert not app.exception and not app.error
    manager = JobManager(tmp_path / "ws")
    job = manager.jobs()[0]
    wait_until(lambda: manager.get(job.job_id).finished, 180, "the training job to finish")
    assert manager.get(job.job_id).state == "done", manager.get(job.job_id).error
    app.run()
    saved = app.dataframe[-1].value
    assert "apptest-tiny" in saved["model"].tolist()

    # The same name again is refused with one sentence.
    app.text_input(key="train_name").set_value("apptest-tiny")
    app.button(key="train_submit").click().run()
    assert any("exists already" in error.value for error in app.error)


def test_the_train_form_is_as_it_was_left_after_a_visit_to_another_page(tmp_path: Path, monkeypatch) -> None:
    """#29: the form kept nothing of what was typed once the page was left (a st.form, unsubmitted)."""
    from intent_core.model.presets import PRESETS

    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = _app().run()
    app.switch_page("pages/models.py").run()
    preset = next(name for name in PRESETS if name != app.selectbox(key="train_preset").value)
    app.selectbox(key="train_preset").set_value(preset).run()
    assert app.number_input(key="train_epochs").value == PRESETS[preset].settings.values()["epochs"]
    app.text_input(key="train_name").set_value("kept-name").run()
    app.number_input(key="train_epochs").set_value(7).run()
    app.multiselect(key="test_ids").set_value([5]).run()
    app.switch_page("pages/playback.py").run()
    assert not app.exception
    app.switch_page("pages/models.py").run()
    assert not app.exception
    assert app.selectbox(key="train_preset").value == preset
    assert app.text_input(key="train_name").value == "kept-name"
    assert app.number_input(key="train_epochs").value == 7
    assert app.multiselect(key="test_ids").value == [5]
    assert app.number_input(key="train_units").value == PRESETS[preset].settings.values()["units"], "the preset's other values"


@pytest.mark.slow
def test_review_page_stores_decisions_and_survives_a_new_session(tmp_path: Path, monkeypatch) -> None:
    from intent_core.store import LabelStore

    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = _app().run()
    app.switch_page("pages/review.py").run()
    assert not app.exception
    assert app.button(key="rv_accept").disabled, "no decision without an annotator name"
    app.sidebar.text_input(key="annotator").set_value("ana").run()
    first = next(m.value for m in app.markdown if m.value.startswith("### Track"))
    app.button(key="rv_accept").click().run()
    app.button(key="rv_left").click().run()
    assert not app.exception and not app.error
    store = LabelStore(tmp_path / "ws" / "labels.sqlite")
    decided = store.table(1).query("status != 'auto'")
    assert decided["status"].tolist() == ["accepted", "corrected"] and decided["annotator"].eq("ana").all()
    assert decided["maneuver"].iloc[1] == "left"
    assert first.startswith(f"### Track {int(decided['track_id'].iloc[0])} ")

    # A new browser session sees the same decisions; undo reverts the last one.
    again = _app().run()
    again.switch_page("pages/review.py").run()
    assert not again.exception
    again.sidebar.text_input(key="annotator").set_value("ana").run()
    again.button(key="rv_undo").click().run()
    assert store.table(1).query("status != 'auto'")["status"].tolist() == ["accepted"]


def test_roads_page_opens_on_a_roadmap_or_from_nothing(small_dataset_dir: Path, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = _app().run()
    app.switch_page("pages/roads.py").run()
    assert not app.exception
    assert app.caption[0].value.startswith("Location 101 · 8 regions · saved in")
    app.button(key="rd_save").click().run()
    assert any("Saved to" in s.value for s in app.success)
    assert (tmp_path / "ws" / "roadmaps" / "ind" / "location_101.roadmap.json").is_file()

    # Edit a region by its boxes and Apply: one run takes the edit (the callback reads the boxes).
    chosen = app.selectbox(key="rd_region").value
    form = region_form_key(chosen, 0)  # the roadmap as opened: no edit yet
    app.text_input(key=f"rd_rename_{form}").set_value("renamed_in")
    app.number_input(key=f"rd_lo_{form}").set_value(10.0)
    app.button(key="rd_apply").click().run()
    assert not app.exception
    work = app.session_state["rd_work_101"]
    renamed = next(road for road in work["roads"] if road["id"] == "renamed_in")
    assert renamed["heading"][0] == 10.0 and "unsaved changes" in app.caption[0].value
    app.selectbox(key="rd_region").set_value("renamed_in").run()
    app.button(key="rd_delete").click().run()
    assert app.caption[0].value.startswith("Location 101 · 7 regions")
    assert "renamed_in" not in [road["id"] for road in app.session_state["rd_work_101"]["roads"]]

    folder = tmp_path / "no_roadmap"
    folder.mkdir()
    for path in small_dataset_dir.glob("08_*"):
        (folder / path.name).write_bytes(path.read_bytes())
    fresh = _app()
    fresh.session_state["_kept_data_dir"] = str(folder)
    fresh.run()
    fresh.switch_page("pages/roads.py").run()
    assert not fresh.exception
    assert "0 regions · no roadmap saved yet" in fresh.caption[0].value
    assert any("No region yet" in info.value for info in fresh.info)


def test_review_save_note_stores_what_is_in_the_box(tmp_path: Path, monkeypatch) -> None:
    """Typing a note and pressing Save note at once (no Ctrl+Enter first) saves the typed text."""
    from intent_core.store import LabelStore

    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = _app().run()
    app.switch_page("pages/review.py").run()
    app.sidebar.text_input(key="annotator").set_value("ana").run()
    heading = next(m.value for m in app.markdown if m.value.startswith("### Track"))
    track = int(heading.split()[2])
    # input() changes the box without a rerun: the click carries it, as a browser does.
    app.text_area(key=f"rv_note_{track}").input("brakes late, then turns")
    app.button(key="rv_save_note").click().run()
    assert not app.exception
    store = LabelStore(tmp_path / "ws" / "labels.sqlite")
    saved = store.get(1, track)
    assert saved.values["note"] == "brakes late, then turns"
    audit = store.audit(1, track)
    assert audit[["annotator", "field", "new"]].values.tolist() == [["ana", "note", "brakes late, then turns"]]

    # Saving the same note again changes nothing and writes nothing.
    app.button(key="rv_save_note").click().run()
    assert store.get(1, track).version == saved.version
    assert len(store.audit(1, track)) == 1


def test_an_interaction_folder_plays_over_its_drawn_map(interaction_dir: Path, tmp_path: Path, monkeypatch) -> None:
    """``streamlit run app.py -- --data DIR`` on an INTERACTION folder: detected, ids mapped, the
    lanelet2 map drawn as the background under the tracks."""
    from intent_core.data import find_recording, load_source
    from intent_core.workspace import Workspace
    from ui.figures import map_extent_m

    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = _app()
    app.session_state["_kept_data_dir"] = str(interaction_dir)
    app.run()
    assert not app.exception
    assert app.sidebar.selectbox(key="recording_key").value == "DR_SMP_Crossing/000"
    assert app.sidebar.selectbox(key="dataset").format_func("detect") == "detect (INTERACTION)"
    data = player_data(app)
    assert data["background"].startswith("data:image/jpeg;base64,") and data["numFrames"] == 900
    recording = load_source(find_recording(interaction_dir, "DR_SMP_Crossing/000"), Workspace(tmp_path / "ws"))
    assert data["extent"] == pytest.approx(list(map_extent_m(recording)))
    x0, x1, y0, y1 = data["extent"]
    assert 950 < x0 < 1000 < 1100 < x1 and 900 < y0 < 1000 < y1 < 1020, "the map's frame, offset 1000 m like INTERACTION's"
    for page in ("pages/review.py", "pages/models.py", "pages/recordings.py"):
        app.switch_page(page).run()
        assert not app.exception and not app.error, page
    assert app.dataframe[0].value["recording"].tolist()[:2] == ["DR_SMP_Crossing/000", "DR_SMP_Crossing/001"]


def test_what_the_model_brings_is_said_under_the_map_so_the_map_never_moves(interaction_dir: Path, tmp_path: Path, monkeypatch) -> None:
    """#31: the shipped model on an INTERACTION folder (10 Hz, a location it never saw): once it
    is in, its notes come below the player, as its error would, and nothing above the map changed."""
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = _app()
    app.session_state["_kept_data_dir"] = str(interaction_dir)
    app.run()

    def main_types(app: AppTest) -> list[str]:
        return [element.type for element in app.main]

    before = main_types(app)
    _model_loaded(app)
    assert not app.exception
    after = main_types(app)
    player_at = after.index("bidi_component")
    assert after[:player_at] == before[: before.index("bidi_component")], "the same elements above the map"
    notes = [caption.value for caption in app.caption if caption.value.startswith("⚠")]
    assert any("resampled" in note for note in notes), notes
    assert len([t for t in after[player_at:] if t == "caption"]) >= len(notes), "the notes come after the player"


def test_roads_page_starts_from_the_map_and_keeps_unsaved_edits(interaction_dir: Path, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = _app()
    app.session_state["_kept_data_dir"] = str(interaction_dir)
    app.run()
    app.switch_page("pages/roads.py").run()
    crossing = location_number("DR_SMP_Crossing")
    assert app.caption[0].value.startswith(f"Location {crossing} · 8 regions · saved in"), "the folder's hand-drawn roadmap"
    app.selectbox(key="rd_region").set_value("N_in").run()
    app.button(key="rd_delete").click().run()
    app.button(key="rd_from_map").click().run()
    assert any("You have unsaved changes: save or revert them first" in e.value for e in app.error)
    assert app.caption[0].value.startswith(f"Location {crossing} · 7 regions"), "the edit is still there"
    app.button(key="rd_revert").click().run()
    app.button(key="rd_from_map").click().run()
    assert not app.exception
    started = escape_markdown("Started from DR_SMP_Crossing.osm: 8 regions, one per arm and direction (not saved yet).")
    assert any(s.value == started for s in app.success), "the message, as text"
    work = app.session_state[f"rd_work_{crossing}"]
    assert [road["id"] for road in work["roads"]] == ["E_in", "E_out", "N_in", "N_out", "W_in", "W_out", "SE_in", "SE_out"]
    assert work["fromMap"]["file"] == "DR_SMP_Crossing.osm" and "unsaved changes" in app.caption[0].value
    # The method says what it guessed: the junction taken and why, what was left out, rows on no road.
    facts = [text.value for text in app.text]
    assert any(f.startswith("Junction: intersection of ") and f.endswith("lanelets, the map's only junction.") for f in facts), facts
    assert any(f.startswith("Lanelets in no region: ") and "the location's junction box" in f for f in facts), facts
    assert any(f.startswith("Moving-vehicle rows on no road (this recording): ") and f.endswith("%.") for f in facts), facts
    app.button(key="rd_save").click().run()
    saved = tmp_path / "ws" / "roadmaps" / "interaction" / f"location_{crossing}.roadmap.json"
    assert json.loads(saved.read_text())["roads"][0]["lanelets"][0]["tags"]["intent:arm"] == "E"


@pytest.mark.parametrize("fixture", ["round_dir", "unid_dir"])
def test_fake_levelx_recordings_open_in_the_app(fixture: str, request: pytest.FixtureRequest, tmp_path: Path, monkeypatch) -> None:
    folder: Path = request.getfixturevalue(fixture)
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = _app()
    app.session_state["_kept_data_dir"] = str(folder)
    app.run()
    assert not app.exception and not app.error
    title = {"round_dir": "rounD", "unid_dir": "uniD"}[fixture]
    assert app.sidebar.selectbox(key="dataset").format_func("detect") == f"detect ({title})"
    assert player_data(app)["background"].startswith("data:image/jpeg")
    app.switch_page("pages/review.py").run()
    assert not app.exception and not app.error
    assert any(m.value.startswith("### Track") for m in app.markdown)


def _model_loaded(app: AppTest) -> AppTest:
    """Say the map is drawn, as the browser's player does (the page holds the model's load until
    then), wait for the load, then run the page again, as its poll would."""
    from ui import context, state

    folder = Path(app.session_state[state.PLAYBACK_MODEL])
    if context.model_load_begun(folder) is None:
        app.session_state[MAP_SHOWN_KEY] = True
        app.run()
    loading = context.model_load_begun(folder)
    assert loading is not None, "the page started the load once the map was drawn"
    loading.result(timeout=300)
    return app.run()


def test_playback_draws_the_map_first_and_the_arrows_once_the_model_is_in(tmp_path: Path, monkeypatch) -> None:
    """#31: a model not yet loaded does not hold up the map: the player gets the agents without
    arrows and a note says the model is loading; once it is in, the arrows come."""
    import shutil

    from intent_core.workspace import SHIPPED_MODELS_DIR
    from ui import context, state
    from ui.player import NO_PREDICTION

    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    copy = tmp_path / "ws" / "models" / "fresh"  # a folder of its own: never loaded in this process
    shutil.copytree(SHIPPED_MODELS_DIR / "intent-base", copy)
    polls: list[Path] = []
    real_poll = context.rerun_when_loaded
    monkeypatch.setattr(context, "rerun_when_loaded", lambda folder: polls.append(folder) or real_poll(folder))
    app = _app()
    app.session_state[state.PLAYBACK_MODEL] = str(copy)
    app.run()
    assert not app.exception
    assert any(caption.value == "⏳ Loading the model fresh: the arrows follow." for caption in app.caption)
    first = player_data(app)
    assert first["window"]["track"] and set(first["window"]["turn"]) == {NO_PREDICTION}, "agents, no arrows yet"
    # Nothing competes with the first map: the load waits until the browser says it is drawn.
    assert first["reportShown"] is True
    assert context.model_load_begun(copy) is None and app.session_state["pb_held_model"] == str(copy)
    app.run()
    assert context.model_load_begun(copy) is None, "a run before the browser's report starts nothing"
    assert polls == [], "no poll for a load that has not begun (it took the first map's time)"
    _model_loaded(app)
    assert polls and set(polls) == {copy}, "the poll, from the run that began the load"
    assert player_data(app)["reportShown"] is False, "the map was shown: no second report"
    assert not any(caption.value.startswith("⏳ Loading the model") for caption in app.caption)
    assert set(player_data(app)["window"]["turn"]) - {NO_PREDICTION}, "the arrows, once the model is in"


def test_playback_explains_the_arrow_colours_under_the_map() -> None:
    """The shipped model is chosen: a line under the map names each arrow colour (#29)."""
    from ui.map_style import INTENTION_COLOURS

    app = _model_loaded(_app().run())
    assert not app.exception
    legends = [element.proto.body for element in app.get("html") if "intent-arrow-legend" in element.proto.body]
    assert len(legends) == 1
    for maneuver, colour in INTENTION_COLOURS.items():
        assert f'background:{colour}"></span> {maneuver}' in legends[0]
    app.selectbox(key="pb_model").set_value("none").run()
    assert not [element for element in app.get("html") if "intent-arrow-legend" in element.proto.body], "no arrows, no legend"


def test_playback_shows_the_reviewed_label_and_who_decided_it(tmp_path: Path, monkeypatch) -> None:
    """A track corrected on Review reads as corrected in Playback, with the annotator; the
    others read automatic (#29). The annotator's name is text, not Markdown."""
    from intent_core.data import load_recording
    from intent_core.labelling import label_recording
    from intent_core.roadmap import Roadmap, roadmap_filename
    from intent_core.store import LabelStore
    from intent_core.workspace import SAMPLE_DATA_DIR

    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    labels = label_recording(
        load_recording(SAMPLE_DATA_DIR, 1, use_cache=False), Roadmap.load(SAMPLE_DATA_DIR / roadmap_filename(101))
    ).labels
    store = LabelStore(tmp_path / "ws" / "labels.sqlite")
    store.import_auto(labels)
    kept = labels[(labels["excluded"] == "") & labels["maneuver"].isin(["straight", "left", "right"])]
    track, other = int(kept["trackId"].iloc[0]), int(kept["trackId"].iloc[1])
    corrected = "u_turn"
    store.decide(1, track, expected_version=store.get(1, track).version, annotator="![x](http://host/x.png)", maneuver=corrected)

    app = _app().run()
    _track_picker(app).set_value(track).run()
    assert not app.exception
    line = next(m.value for m in app.markdown if m.value.startswith(f"**Track {track}**"))
    assert f"maneuver **{corrected}** · reviewed by \\!\\[x\\]\\(http://host/x\\.png\\) (corrected)" in line, line
    _track_picker(app).set_value(other).run()
    line = next(m.value for m in app.markdown if m.value.startswith(f"**Track {other}**"))
    assert f"maneuver **{kept['maneuver'].iloc[1]}** · automatic" in line, line


def test_a_model_asked_for_by_another_page_draws_playbacks_arrows(tmp_path: Path, monkeypatch) -> None:
    """Review's "Open in Playback" leaves the inspected model in the state: Playback uses it, not
    the shipped default, and shows no warning about it (#29)."""
    import shutil

    from intent_core.workspace import SHIPPED_MODELS_DIR
    from ui import state

    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    copy = tmp_path / "ws" / "models" / "inspected"
    shutil.copytree(SHIPPED_MODELS_DIR / "intent-base", copy)
    app = _app()
    app.session_state[state.PLAYBACK_MODEL] = str(copy)
    app.run()
    assert not app.exception and not app.warning
    assert app.selectbox(key=state.PLAYBACK_MODEL).value == str(copy)


def test_playbacks_address_opens_a_frame_track_and_model_and_follows_what_is_shown() -> None:
    """#29: ?recording=02&frame=312&track=3&model=none opens recording 02 paused at frame 312
    with track 3 and no arrows; a pick and a jump go back into the address, so a reload keeps them."""
    app = _app()
    app.query_params.update({"recording": "02", "frame": "312", "track": "3", "model": "none"})
    app.run()
    assert not app.exception
    assert app.sidebar.selectbox(key="recording_key").value == "02"
    data = player_data(app)
    assert data["start"]["frame"] == 312 and data["selected"] == 3
    assert app.selectbox(key="pb_model").value == "none"
    assert app.query_params["recording"] == "02" and app.query_params["frame"] == "312" and app.query_params["track"] == "3"
    app.number_input(key="pb_jump").set_value(20.0).run()
    _track_picker(app).set_value(5).run()
    assert app.query_params["frame"] == "500" and app.query_params["track"] == "5" and app.query_params["model"] == "none"

    # A value that does not fit is left out: the page's own default stands.
    wrong = _app()
    wrong.query_params.update({"frame": "999999", "track": "notanumber", "model": "gone"})
    wrong.run()
    assert not wrong.exception and player_data(wrong)["start"]["frame"] == 0 and player_data(wrong)["selected"] is None


def test_playback_with_an_unreadable_label_store_shows_the_automatic_labels(tmp_path: Path, monkeypatch) -> None:
    """A broken labels.sqlite costs the reviewed labels, with one sentence, never the page."""
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    (tmp_path / "ws").mkdir()
    (tmp_path / "ws" / "labels.sqlite").write_bytes(b"not a database at all" * 100)
    app = _app().run()
    assert not app.exception
    assert any(w.value.startswith("The label store cannot be read (") for w in app.warning)
    assert any(w.value.endswith("showing the automatic labels.") for w in app.warning)
    _track_picker(app).set_value(3).run()
    assert any(m.value.startswith("**Track 3**") and "· automatic" in m.value for m in app.markdown)


def test_a_downloads_top_folder_names_its_data_subfolder_and_opens_it_in_one_click(small_dataset_dir: Path, tmp_path: Path) -> None:
    download = tmp_path / "inD-dataset-v1.0"
    (download / "data").mkdir(parents=True)
    for path in small_dataset_dir.glob("07_*"):
        (download / "data" / path.name).write_bytes(path.read_bytes())
    app = _app()
    app.session_state["_kept_data_dir"] = str(download)
    app.run()
    assert not app.exception
    assert any(
        escape_markdown(
            f"its subfolder data/ holds 1 recording (where a download keeps them): point the data folder at {download / 'data'}."
        )
        in e.value
        for e in app.sidebar.error
    )
    app.sidebar.button(key="data_dir_suggested").click().run()
    assert not app.exception and not app.sidebar.error
    assert app.sidebar.text_input(key="data_dir").value == str(download / "data")
    assert app.sidebar.selectbox(key="recording_key").value == "07"
    assert player_data(app)["numFrames"] == 750
