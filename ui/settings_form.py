"""A form for model settings, built from their definitions in :mod:`intent_core.model.settings`
(labels, help, choices, bounds): a new setting appears here without a line of page code."""

from __future__ import annotations

from typing import Any

import streamlit as st

from intent_core.model.settings import CONFIG_PARTS, ModelSettings, Setting, settings_of
from ui.state import KEPT_PREFIX, keep, restore, set_kept


def form_settings() -> list[Setting]:
    """The settings a form shows, in the order the parts define them."""
    return [s for part in CONFIG_PARTS for s in settings_of(part)]


def widget_key(prefix: str, setting: Setting) -> str:
    """The session-state key of a setting's widget."""
    return f"{prefix}_{setting.name}"


def widget_value(setting: Setting, value: Any) -> Any:
    """A setting's value as its widget holds it (an optional number off is 0)."""
    if setting.optional and value is None:
        return 0
    if setting.kind is float:
        return round(float(value), 6)
    return value


def fill_form(prefix: str, settings: ModelSettings) -> None:
    """Put every setting of ``settings`` into its widget's state and its kept copy (a preset
    picked): the values outlive a visit to another page (:func:`ui.state.restore`)."""
    values = settings.values()
    for setting in form_settings():
        set_kept(widget_key(prefix, setting), widget_value(setting, values[setting.name]))


def form_filled(prefix: str) -> bool:
    """Whether the form's values are kept in this session (filled once, by a preset)."""
    return all(KEPT_PREFIX + widget_key(prefix, setting) in st.session_state for setting in form_settings())


def _float_format(setting: Setting) -> str:
    return "%.2f" if setting.step is not None and setting.step >= 0.01 else "%.5f"


def setting_widget(container: Any, prefix: str, setting: Setting) -> Any:
    """One setting's widget in ``container``, given its kept value (:func:`fill_form` first) and
    keeping every change; returns its value."""
    key = widget_key(prefix, setting)
    restore(key, None)
    kept = {"key": key, "help": setting.help, "on_change": keep, "args": (key,)}
    if setting.choices is not None:
        return container.selectbox(setting.label, list(setting.choices), **kept)
    if setting.kind is bool:
        return container.checkbox(setting.label, **kept)
    if setting.kind is int:
        return container.number_input(
            setting.label, int(setting.minimum or 0), int(setting.maximum or 10**6), step=int(setting.step or 1), **kept
        )
    return container.number_input(
        setting.label,
        float(setting.minimum or 0.0),
        float(setting.maximum or 1e6),
        step=setting.step,
        format=_float_format(setting),
        **kept,
    )


def settings_form_ui(prefix: str, columns: int = 4) -> dict[str, Any]:
    """Every setting's widget, ``columns`` to a row (bools last); returns the values by name."""
    ordered = sorted(form_settings(), key=lambda s: s.kind is bool)
    values: dict[str, Any] = {}
    for start in range(0, len(ordered), columns):
        row = st.columns(columns)
        for column, setting in zip(row, ordered[start : start + columns], strict=False):
            values[setting.name] = setting_widget(column, prefix, setting)
    return values
