"""Session state from the URL and the user: annotator names, addresses, Markdown escaped."""

from __future__ import annotations

import pandas as pd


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

    from intent_core.store import LabelStore
    from tests.fakes.app_pages import open_page as _page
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
