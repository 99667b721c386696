"""AppTest smoke tests of the Streamlit entry point."""

from __future__ import annotations

from pathlib import Path

from streamlit.testing.v1 import AppTest

from intent_core.workspace import REPO_ROOT

APP = str(REPO_ROOT / "app.py")


def test_app_lists_the_bundled_recordings() -> None:
    app = AppTest.from_file(APP, default_timeout=60).run()
    assert not app.exception
    table = app.dataframe[0].value
    assert table["recording"].tolist() == ["01", "02", "03", "04", "05", "06"]
    assert set(table["location"]) == {101, 102}


def test_app_shows_a_clear_error_for_a_missing_folder(tmp_path: Path) -> None:
    app = AppTest.from_file(APP, default_timeout=60)
    app.session_state["data_dir"] = str(tmp_path / "missing")
    app.run()
    assert not app.exception
    assert len(app.error) == 1
    assert "does not exist" in app.error[0].value
