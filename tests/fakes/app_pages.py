"""Opening the app's pages in Streamlit's AppTest, and finding what they show."""

from __future__ import annotations

from typing import Any, Final

from streamlit.testing.v1 import AppTest

from intent_core.workspace import REPO_ROOT

APP: Final[str] = str(REPO_ROOT / "studio.py")
PAGE_TIMEOUT_S: Final[float] = 180.0
"""A page's first run imports the app's modules on a busy 2-core machine."""


def open_page(path: str) -> AppTest:
    """The app run once, then switched to the page at ``path`` (e.g. ``pages/roads.py``), with no exception."""
    app = AppTest.from_file(APP, default_timeout=PAGE_TIMEOUT_S).run()
    app.switch_page(path).run()
    assert not app.exception
    return app


def caption_with(app: AppTest, text: str) -> str:
    """The first caption of the page that starts with ``text``."""
    return next(caption.value for caption in app.caption if caption.value.startswith(text))


def stretch_table(mixed: Any) -> Any:
    """The one Arrow table (a ``pyarrow.Table``) of a component's mixed data (its proto's ``mixed``):
    the stretch's row columns."""
    import pyarrow as pa

    (blob,) = mixed.arrow_blobs.values()
    return pa.ipc.open_stream(blob.data).read_all()


def player_data(app: AppTest) -> dict:
    """The data the page sent to the browser player (AppTest cannot run the player itself): the
    JSON, with the stretch's row columns (sent as Arrow) read back into ``window`` as lists."""
    import json

    (component,) = [element for element in app.main if element.type == "bidi_component"]
    data = json.loads(component.proto.mixed.json)
    table = stretch_table(component.proto.mixed)
    data["window"].update({name: table.column(name).to_pylist() for name in table.column_names if not name.startswith("__")})
    return data
