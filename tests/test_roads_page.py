"""The Roads page's forms belong to what they edit (#29): a new roadmap gives the region form its
values, one click adds a named region, and a save shows at once."""

from __future__ import annotations

import json
from pathlib import Path

from intent_core.roadmap import roadmap_filename
from tests.fakes.app_pages import caption_with, open_page
from ui.roads import region_form_key
from ui.state import escape_markdown

# A small square on the sample's location 101, away from its roads (dataset metres).
SQUARE = [[20.0, -20.0], [30.0, -20.0], [30.0, -30.0], [20.0, -30.0]]


def _road(app, road_id: str) -> dict:
    return next(road for road in app.session_state["rd_work_101"]["roads"] if road["id"] == road_id)


def _form(app, road_id: str) -> str:
    # AppTest's session state has no .get: the version is absent until the first change.
    version = app.session_state["rd_work_version_101"] if "rd_work_version_101" in app.session_state else 0  # noqa: SIM401
    return region_form_key(road_id, version)


def test_the_region_form_shows_the_map_made_region_after_start_from_the_map(tmp_path: Path, monkeypatch) -> None:
    """The issue's flow: a region picked on the hand-drawn roadmap, a value typed and not applied,
    Start from the map, Apply, Save: the saved file holds the map's heading, not the old form's."""
    workspace = tmp_path / "ws"
    monkeypatch.setenv("INTENT_WORKSPACE", str(workspace))
    app = open_page("pages/roads.py")
    app.selectbox(key="rd_region").set_value("N_in").run()
    hand = _road(app, "N_in")
    old_form = _form(app, "N_in")
    assert app.number_input(key=f"rd_lo_{old_form}").value == hand["heading"][0]
    app.number_input(key=f"rd_lo_{old_form}").set_value(123.0).run()

    app.button(key="rd_from_map").click().run()
    assert not app.exception
    made = _road(app, "N_in")
    assert made["heading"] != hand["heading"], "the map's N_in differs from the hand-drawn one"
    form = _form(app, "N_in")
    assert form != old_form
    assert app.number_input(key=f"rd_lo_{form}").value == made["heading"][0]
    assert app.number_input(key=f"rd_hi_{form}").value == made["heading"][1]

    app.button(key="rd_apply").click().run()
    assert _road(app, "N_in")["heading"] == made["heading"]
    app.button(key="rd_save").click().run()
    saved = workspace / "roadmaps" / "ind" / roadmap_filename(101)
    on_disk = next(road for road in json.loads(saved.read_text())["roads"] if road["id"] == "N_in")
    assert on_disk["heading"] == made["heading"]
    # The page drawn after the save already says so: the workspace file, nothing unsaved.
    caption = caption_with(app, "Location 101")
    assert f"saved in `{saved}`" in caption and "unsaved changes" not in caption
    assert any(message.value.startswith(escape_markdown(f"Saved to {saved}")) for message in app.success)


def test_an_applied_edit_gives_a_fresh_form_and_revert_forgets_it(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = open_page("pages/roads.py")
    chosen = app.selectbox(key="rd_region").value
    original = _road(app, chosen)
    app.number_input(key=f"rd_lo_{_form(app, chosen)}").set_value(5.0)
    app.button(key="rd_apply").click().run()
    edited = _road(app, chosen)
    assert edited["heading"][0] == 5.0 and "unsaved changes" in caption_with(app, "Location 101")
    assert app.number_input(key=f"rd_lo_{_form(app, chosen)}").value == 5.0
    app.button(key="rd_revert").click().run()
    assert _road(app, chosen) == original
    assert app.number_input(key=f"rd_lo_{_form(app, chosen)}").value == original["heading"][0]
    assert "unsaved changes" not in caption_with(app, "Location 101")


def test_one_click_adds_a_named_region_and_a_nameless_one_is_refused(tmp_path: Path, monkeypatch) -> None:
    """The name typed reaches the server with the click (the button is never disabled by a stale
    empty name), and the next drawn region starts with an empty form."""
    monkeypatch.setenv("INTENT_WORKSPACE", str(tmp_path / "ws"))
    app = open_page("pages/roads.py")
    app.session_state["rd_pending"] = SQUARE
    app.run()
    app.button(key="rd_add").click().run()
    assert any(error.value == escape_markdown("Name the region first (for example N_in).") for error in app.error)
    assert len(app.session_state["rd_work_101"]["roads"]) == 8
    app.text_input(key="rd_name").set_value("parking_in")
    app.number_input(key="rd_lo").set_value(10.0)
    app.number_input(key="rd_hi").set_value(50.0)
    app.button(key="rd_add").click().run()
    assert not app.exception
    assert _road(app, "parking_in") == {"id": "parking_in", "polygon": SQUARE, "heading": [10.0, 50.0]}
    assert "rd_pending" not in app.session_state and "rd_name" not in app.session_state


def test_a_message_stays_up_through_a_pick_and_goes_with_the_next_change(tmp_path: Path, monkeypatch) -> None:
    """A save's "Saved to" is still there after a rerun of another cause (another region picked),
    and gives way to the next change's message (an applied edit)."""
    workspace = tmp_path / "ws"
    monkeypatch.setenv("INTENT_WORKSPACE", str(workspace))
    app = open_page("pages/roads.py")
    app.button(key="rd_save").click().run()
    saved_text = escape_markdown(f"Saved to {workspace / 'roadmaps' / 'ind' / roadmap_filename(101)}")

    def saved_shown() -> bool:
        return any(message.value.startswith(saved_text) for message in app.success)

    assert saved_shown()
    ids = [road["id"] for road in app.session_state["rd_work_101"]["roads"]]
    other = next(road_id for road_id in ids if road_id != app.selectbox(key="rd_region").value)
    app.selectbox(key="rd_region").set_value(other).run()
    assert saved_shown(), "a pick changes no roadmap: the save's message stays"
    app.number_input(key=f"rd_lo_{_form(app, other)}").set_value(7.0)
    app.button(key="rd_apply").click().run()
    assert not saved_shown()
    assert [message.value for message in app.success] == [escape_markdown("Roadmap updated (not saved yet).")]
    app.run()
    assert [message.value for message in app.success] == [escape_markdown("Roadmap updated (not saved yet).")]
    app.button(key="rd_revert").click().run()  # a change that says nothing: what was said is past
    assert not app.success
    assert not app.exception
