"""Every session-state key the app keeps outside a widget, and the actions across pages.

Widget keys stay beside their widgets, named ``<page prefix>_<what>``: ``pb_`` Playback, ``rd_``
Roads, ``rv_`` Review, ``train_``/``eval_``/``ablation_`` Models. The keys here are the ones a
page reads back later or another page writes, so they are spelled once.
"""

from __future__ import annotations

import unicodedata
from collections.abc import Callable, Hashable, Mapping
from pathlib import Path
from typing import Any, Final, TypeVar

import streamlit as st

from intent_core.data import RecordingSource
from intent_core.workspace import PAGES_DIR
from ui.playback_state import PlaybackState

PLAYBACK_PAGE: Final[str] = str(PAGES_DIR / "playback.py")
KEPT_PREFIX: Final[str] = "_kept_"
"""Widgets are per page, so their state is dropped on a page switch: a copy lives under this prefix."""

DATA_DIR: Final[str] = "data_dir"
DATASET: Final[str] = "dataset"
RECORDING: Final[str] = "recording_key"
ANNOTATOR: Final[str] = "annotator"
SELECTED_TRACK: Final[str] = "pb_selected_track"
REVIEW_POSITION: Final[str] = "rv_position"
PLAYBACK_MODEL: Final[str] = "pb_model"
"""The Playback page's model picker (a folder, or "none")."""
RECORDING_QUERY_PARAM: Final[str] = "recording"
FRAME_QUERY_PARAM: Final[str] = "frame"
TRACK_QUERY_PARAM: Final[str] = "track"
MODEL_QUERY_PARAM: Final[str] = "model"
"""Playback's address holds what it shows (?recording=01&frame=312&track=3&model=intent-base): a
link opens exactly that, and a reload keeps it."""


def playback_from_url(params: Mapping[str, str], num_frames: int, track_ids: set[int], model_names: dict[str, str]) -> dict[str, Any]:
    """What Playback's address asks for, checked: ``frame`` (within the recording), ``track`` (one
    of it), ``model`` (a folder, by the name shown in ``model_names``: name -> folder). A value
    that does not fit is left out (the page's own default stands)."""
    wanted: dict[str, Any] = {}
    frame, track, model = params.get(FRAME_QUERY_PARAM), params.get(TRACK_QUERY_PARAM), params.get(MODEL_QUERY_PARAM)
    if frame is not None and str(frame).isdigit() and int(frame) < num_frames:
        wanted["frame"] = int(frame)
    if track is not None and str(track).isdigit() and int(track) in track_ids:
        wanted["track"] = int(track)
    if model == "none" or model in model_names:
        wanted["model"] = "none" if model == "none" else model_names[model]
    return wanted


def playback_url(recording_key: str, frame: int | None, track: int | None, model: str | None) -> dict[str, str]:
    """The address fields of what Playback shows (``frame`` None while playing: no address churn)."""
    fields = {RECORDING_QUERY_PARAM: recording_key}
    if frame is not None:
        fields[FRAME_QUERY_PARAM] = str(int(frame))
    if track is not None:
        fields[TRACK_QUERY_PARAM] = str(int(track))
    if model is not None:
        fields[MODEL_QUERY_PARAM] = "none" if model == "none" else Path(model).name
    return fields


EVALUATION: Final[str] = "eval_result"

T = TypeVar("T")


ANNOTATOR_QUERY_PARAM: Final[str] = "annotator"
MAX_ANNOTATOR_CHARS: Final[int] = 80


def clean_annotator(name: object) -> str:
    """An annotator name as stored: printable, trimmed, at most MAX_ANNOTATOR_CHARS long ("" for
    anything else, such as a list from a repeated URL parameter)."""
    if not isinstance(name, str):
        return ""
    printable = "".join(character for character in name if character.isprintable())
    return printable.strip()[:MAX_ANNOTATOR_CHARS].strip()


MARKDOWN_SPECIALS: Final[str] = "\\`*_{}[]<>()#+-.!|~"


def escape_markdown(text: object) -> str:
    """``text`` as literal Markdown: every character Markdown could read as markup backslashed,
    so a name like ``![x](http://host/x.png)`` shows as typed and fetches nothing; control, bidi
    and zero-width characters (which reorder or hide what is shown) as visible ``⟨U+202E⟩``."""
    return "".join(
        f"\\{character}" if character in MARKDOWN_SPECIALS
        else f"⟨U+{ord(character):04X}⟩" if unicodedata.category(character) in ("Cc", "Cf") and character not in "\n\t"
        else character
        for character in str(text)
    )  # fmt: skip


def restore(key: str, default: object) -> None:
    """Give a sidebar widget back the value kept for it (``default`` the first time)."""
    state = st.session_state
    state.setdefault(KEPT_PREFIX + key, default)
    state[key] = state[KEPT_PREFIX + key]


def keep(key: str) -> None:
    """Keep a sidebar widget's value for the next page (its on_change callback)."""
    st.session_state[KEPT_PREFIX + key] = st.session_state[key]


def set_kept(key: str, value: object) -> None:
    """Set a sidebar widget's value and its kept copy."""
    st.session_state[key] = st.session_state[KEPT_PREFIX + key] = value


def _source_key(source: RecordingSource) -> str:
    return f"{source.dataset}:{source.folder}:{source.key}"


def playback_state_key(source: RecordingSource) -> str:
    """Where the playback position of one recording lives."""
    return f"pb_state_{_source_key(source)}"


def playback_state(source: RecordingSource) -> PlaybackState:
    """The recording's playback state (a fresh one at frame 0 the first time)."""
    return st.session_state.setdefault(playback_state_key(source), PlaybackState())


def set_playback_state(source: RecordingSource, state: PlaybackState) -> None:
    """Store the recording's playback state."""
    st.session_state[playback_state_key(source)] = state


def open_in_playback(source: RecordingSource, frame: int, track: int | None = None, model: str | None = None) -> None:
    """Switch to Playback, paused at ``frame`` of ``source`` with ``track`` selected and, when
    given, ``model`` (its folder) drawing the arrows: what was being looked at, not the default."""
    set_playback_state(source, PlaybackState(frame=int(frame)))
    st.session_state[SELECTED_TRACK] = None if track is None else int(track)
    if model is not None:
        st.session_state[PLAYBACK_MODEL] = str(model)
    st.switch_page(PLAYBACK_PAGE)


def flash(page: str, kind: str, text: str, until: Hashable | None = None) -> None:
    """A message (``kind`` success, info, warning or error) to show on ``page``'s next run: once,
    or with ``until`` (a token of what the page shows) on every run while the page's token is still
    that one, so a rerun of another cause (a pick, the map redrawn) does not take it away before it
    was read."""
    st.session_state[f"{page}_message"] = (kind, escape_markdown(text), until)  # names and errors in it are text


TOAST_ICONS: Final[dict[str, str]] = {"success": "✅", "info": "ℹ️", "warning": "⚠️", "error": "⚠️"}


def show_flash(page: str, *, toast: bool = False, token: Hashable | None = None) -> None:
    """Show ``page``'s pending message, if any, as a box, or with ``toast`` as a toast that leaves
    the layout alone (errors stay up longer); then forget it, unless it was flashed ``until`` this
    run's ``token``. One flashed until another token is forgotten unseen: what it said is past."""
    key = f"{page}_message"
    message = st.session_state.get(key)
    if not message:
        return
    kind, text, until = message  # the one shape flash writes
    if until is None or until != token:
        st.session_state.pop(key, None)
        if until is not None:
            return  # flashed until another token: what it said is past
    if toast:
        st.toast(text, icon=TOAST_ICONS.get(kind), duration="long" if kind in ("warning", "error") else "short")
    else:
        getattr(st, kind)(text)


def session_object(key: tuple[Any, ...], make: Callable[[], T], slot: str) -> T:
    """One object per session for ``key`` in ``slot`` (made again when the key changes): for
    per-session caches such as a playback's prediction blocks."""
    held = st.session_state.get(slot)
    if held is None or held[0] != key:
        held = (key, make())
        st.session_state[slot] = held
    return held[1]
