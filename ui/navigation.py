"""The app's pages and navigation, shared by studio.py (the script app.py serves) and the pages' own guard."""

from __future__ import annotations

from typing import Final

import streamlit as st
from streamlit.runtime.scriptrunner_utils.exceptions import StopException

from intent_core.threads import warm_torch_in_background
from intent_core.workspace import PAGES_DIR

APP_TITLE: Final[str] = "INTENT Studio"
TOP_PADDING_REM: Final[float] = 2.5
SCRIPT_RUNS_KEY: Final[str] = "_intent_script_runs"
"""Session-state count of this session's whole-script runs, also written into the page (below)."""
HOLD_TORCH_KEY: Final[str] = "_intent_hold_torch"
"""Session state: this run leaves torch's warm-up to later (:func:`hold_torch_warm_up`)."""


def run_navigation() -> None:
    """Page settings, the navigation, then the page the URL asks for."""
    pages_dir = PAGES_DIR
    navigation = st.navigation(
        [
            st.Page(pages_dir / "playback.py", title="Playback", default=True),
            st.Page(pages_dir / "roads.py", title="Roads"),
            st.Page(pages_dir / "review.py", title="Review"),
            st.Page(pages_dir / "models.py", title="Models"),
            st.Page(pages_dir / "recordings.py", title="Recordings"),
        ]
    )
    # Each browser tab says which page it holds ("Review · INTENT Studio").
    st.set_page_config(page_title=f"{navigation.title} · {APP_TITLE}", layout="wide")
    # Less empty space above the title, so the map and its controls fit a 1366x768 window.
    st.html(f"<style>[data-testid='stMainBlockContainer'] {{ padding-top: {TOP_PADDING_REM}rem; }}</style>")
    st.session_state.pop(HOLD_TORCH_KEY, None)
    try:
        navigation.run()
    except StopException:
        _mark_script_run_finished()
        raise
    _mark_script_run_finished()


def _mark_script_run_finished() -> None:
    """A hidden ``data-intent-runs="N"`` element, the last thing the run writes: a browser (or a
    test) that saw N before an action knows its rerun has come through once it reads N + 1. A run
    cut short by ``st.rerun`` writes none: only the run that follows counts."""
    runs = int(st.session_state.get(SCRIPT_RUNS_KEY, 0)) + 1
    st.session_state[SCRIPT_RUNS_KEY] = runs
    st.sidebar.html(f'<div data-intent-runs="{runs}" hidden></div>')
    # torch comes in once the first page is out, not beside it: its imports hold the interpreter
    # (a first map 0.7 s later on 2 cores).
    if not st.session_state.pop(HOLD_TORCH_KEY, False):
        warm_torch_in_background()


def hold_torch_warm_up() -> None:
    """Leave torch's warm-up out of this run's end: the page starts it itself once the browser
    has what it waits for (Playback: its first map). A page that is out of the server is not yet
    on screen: the browser still fetches the scripts of its widgets from this server, and torch's
    imports (its native library is loaded holding the interpreter for about 0.5 s) delayed them."""
    st.session_state[HOLD_TORCH_KEY] = True


def ensure_app_navigation() -> None:
    """Run every page through the app's navigation.

    A ``pages/`` folder beside studio.py makes Streamlit, until ``st.navigation`` has run once in the
    server process, execute a page's URL directly (multipage "v1"), skipping studio.py: a refresh of
    /models right after a restart would lose the navigation and page settings. Then the page runs
    the navigation itself, which runs this same page again inside it, and stops its own run.
    """
    from streamlit.runtime.pages_manager import PagesManager

    if PagesManager.uses_pages_directory:
        run_navigation()
        st.stop()
