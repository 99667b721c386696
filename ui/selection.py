"""Reading Plotly selection events (kept apart from the pages so it can be unit-tested)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def clicked_track(event: Mapping[str, Any] | None) -> int | None:
    """The trackId (customdata) of the first selected point of a map selection event, if any."""
    if not event:
        return None
    selection = event.get("selection") or {}
    for point in selection.get("points") or []:
        data = point.get("customdata")
        if isinstance(data, list):
            data = data[0] if data else None
        if data is not None:
            try:
                return int(data)
            except (TypeError, ValueError):
                continue
    return None
