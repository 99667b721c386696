"""Keyboard shortcuts: a key press clicks the page button with the given label.

Streamlit has no key bindings of its own; a tiny script in a zero-height component listens on
the app's document and clicks the matching button, so a shortcut does exactly what the click does.
"""

from __future__ import annotations

import json
from collections.abc import Mapping

import streamlit as st

_SCRIPT = """
<script>
const bindings = %s;
const doc = window.parent.document;
if (doc.__intentKeys) { doc.removeEventListener('keydown', doc.__intentKeys); }
doc.__intentKeys = (event) => {
  const target = event.target;
  if (target && (['INPUT', 'TEXTAREA', 'SELECT'].includes(target.tagName) || target.isContentEditable)) { return; }
  const key = (event.shiftKey ? 'Shift+' : '') + (event.code === 'Space' ? 'Space' : event.key);
  const labels = bindings[key];
  if (!labels) { return; }
  // Streamlit's own buttons only, visible and enabled (it also renders hidden copies).
  const buttons = [...doc.querySelectorAll('button[data-testid^="stBaseButton"]')];
  const button = buttons.find(b => labels.includes(b.innerText.trim()) && !b.disabled && b.offsetParent !== null);
  if (button) { event.preventDefault(); button.click(); }
};
doc.addEventListener('keydown', doc.__intentKeys);
</script>
"""


def keyboard_shortcuts(bindings: Mapping[str, list[str]]) -> None:
    """``bindings`` maps a key ("Space", "ArrowLeft", "Shift+ArrowRight", "a") to button labels."""
    # The HTML is ours (no user input): st.iframe runs it with same-origin access to the app.
    st.iframe(_SCRIPT % json.dumps(dict(bindings)), height=1)
