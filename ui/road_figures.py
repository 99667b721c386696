"""Figures of the road editor (plain dicts): the regions over the map, and a polar histogram."""

from __future__ import annotations

from typing import Any, Final

import numpy as np
import shapely

from intent_core.data.recording import Recording
from ui.figures import map_extent_m

REGION_COLOURS: Final[tuple[str, ...]] = (
    "#e63946",
    "#457b9d",
    "#2a9d8f",
    "#e9c46a",
    "#f4a261",
    "#8338ec",
    "#06d6a0",
    "#ff006e",
    "#3a86ff",
    "#fb5607",
)
LASSO_GRID_STEP_M: Final[float] = 1.5


def region_labels(roads: list[dict[str, Any]]) -> list[tuple[float, float, str]]:
    """One label per polygon (x, y, text): roads drawn on the same polygon (an entry and an exit
    lane of one arm) share it, so their names do not print over each other. "N_in" and "N_out"
    on one polygon read "N in / out"; other names are joined with " / "."""
    groups: dict[tuple[tuple[float, float], ...], list[str]] = {}
    for road in roads:
        key = tuple((round(float(x), 2), round(float(y), 2)) for x, y in road["polygon"])
        groups.setdefault(key, []).append(str(road["id"]))
    labels: list[tuple[float, float, str]] = []
    for polygon, names in groups.items():
        prefixes = {name.rsplit("_", 1)[0] for name in names}
        if len(names) > 1 and len(prefixes) == 1 and all("_" in name for name in names):
            text = f"{prefixes.pop()} " + " / ".join(name.rsplit("_", 1)[1] for name in names)
        else:
            text = " / ".join(names)
        x, y = _label_point(shapely.Polygon(polygon), [(lx, ly) for lx, ly, _ in labels])
        labels.append((x, y, text))
    return labels


def _label_point(polygon: shapely.Polygon, taken: list[tuple[float, float]]) -> tuple[float, float]:
    """Where a region's label goes: inside it, along its long axis, as far as it can from the
    labels already placed (an entry and an exit side by side would print over each other at
    their centres)."""
    centre = polygon.representative_point()
    if not taken or not polygon.is_valid or polygon.area <= 0:
        return float(centre.x), float(centre.y)
    corners = np.asarray(polygon.minimum_rotated_rectangle.exterior.coords)[:4]
    sides = np.diff(np.vstack([corners, corners[:1]]), axis=0)
    axis = sides[int(np.argmax(np.linalg.norm(sides, axis=1)))]
    middle = corners.mean(axis=0)
    candidates = [middle + share * axis for share in np.linspace(-0.4, 0.4, 9)]
    inside = [point for point in candidates if polygon.contains(shapely.Point(point))] or [np.array([centre.x, centre.y])]
    placed = np.asarray(taken)
    best = max(inside, key=lambda point: float(np.min(np.linalg.norm(placed - point, axis=1))))
    return float(best[0]), float(best[1])


def region_map_figure(
    recording: Recording,
    roads: list[dict[str, Any]],
    *,
    background: str | None,
    pending: list[list[float]] | None = None,
    highlight: tuple[np.ndarray, np.ndarray] | None = None,
    height_px: int = 620,
) -> dict[str, Any]:
    """Regions filled and labelled (overlaps show as darker blends); a faint point grid makes the
    whole map lasso-selectable (Plotly selects on traces, not on the background image)."""
    x0, x1, y0, y1 = map_extent_m(recording)
    gx, gy = np.meshgrid(np.arange(x0, x1, LASSO_GRID_STEP_M), np.arange(y0, y1, LASSO_GRID_STEP_M))
    traces: list[dict[str, Any]] = [{
        "type": "scattergl", "x": np.round(gx.ravel(), 2).tolist(), "y": np.round(gy.ravel(), 2).tolist(), "mode": "markers",
        "marker": {"size": 3, "color": "rgba(255,255,255,0.04)"}, "hoverinfo": "skip", "showlegend": False, "name": "grid",
    }]  # fmt: skip
    for index, road in enumerate(roads):
        colour = REGION_COLOURS[index % len(REGION_COLOURS)]
        ring = road["polygon"] + road["polygon"][:1]
        lo, hi = road["heading"]
        traces.append(
            {
                "type": "scatter",
                "x": [p[0] for p in ring],
                "y": [p[1] for p in ring],
                "mode": "lines",
                "fill": "toself",
                "fillcolor": colour + "55",
                "line": {"color": colour, "width": 2},
                "name": road["id"],
                "hovertemplate": f"{road['id']}<br>heading {lo:g}°–{hi:g}°<extra></extra>",
            }
        )
    for x, y, text in region_labels(roads):
        traces.append(
            {
                "type": "scatter",
                "x": [x],
                "y": [y],
                "mode": "text",
                "text": [text],
                "showlegend": False,
                "textfont": {"color": "#ffffff", "size": 13, "family": "Arial Black"},
                "hoverinfo": "skip",
            }
        )
    if pending:
        ring = pending + pending[:1]
        traces.append(
            {
                "type": "scatter",
                "x": [p[0] for p in ring],
                "y": [p[1] for p in ring],
                "mode": "lines",
                "line": {"color": "#ffffff", "width": 3, "dash": "dot"},
                "name": "new region",
                "hoverinfo": "skip",
            }
        )
    if highlight is not None and len(highlight[0]):
        traces.append(
            {
                "type": "scatter",
                "x": np.round(highlight[0], 2).tolist(),
                "y": np.round(highlight[1], 2).tolist(),
                "mode": "lines",
                "line": {"color": "#ffff00", "width": 3},
                "name": "selected track",
                "hoverinfo": "skip",
            }
        )
    layout: dict[str, Any] = {
        "height": height_px, "margin": {"l": 0, "r": 0, "t": 0, "b": 0}, "dragmode": "lasso", "uirevision": "roads",
        "xaxis": {"range": [x0, x1], "visible": False, "constrain": "domain"},
        "yaxis": {"range": [y0, y1], "visible": False, "scaleanchor": "x", "scaleratio": 1},
        "legend": {"orientation": "h", "y": 0.01, "x": 0.01, "bgcolor": "rgba(255,255,255,0.75)"}, "plot_bgcolor": "#5f7452",
    }  # fmt: skip
    if background is not None:
        layout["images"] = [{"source": background, "xref": "x", "yref": "y", "x": x0, "y": y1, "sizex": x1 - x0, "sizey": y1 - y0,
                             "sizing": "stretch", "layer": "below"}]  # fmt: skip
    return {"data": traces, "layout": layout}


def heading_rose(headings_deg: np.ndarray, ranges: list[tuple[float, float]] | None = None, bin_deg: float = 10.0) -> dict[str, Any]:
    """Polar histogram of headings (0° = +x, counter-clockwise, as in the dataset), with ranges shaded."""
    counts, edges = np.histogram(np.mod(headings_deg, 360.0), bins=np.arange(0.0, 360.0 + bin_deg, bin_deg))
    traces: list[dict[str, Any]] = [{"type": "barpolar", "r": counts.tolist(), "theta": (edges[:-1] + bin_deg / 2).tolist(), "width": bin_deg,
                                     "marker": {"color": "#457b9d"}, "name": "moving vehicles"}]  # fmt: skip
    for lo, hi in ranges or []:
        span = (hi - lo) % 360.0 or 360.0
        theta = (lo + np.linspace(0.0, span, 40)) % 360.0
        top = float(counts.max()) if counts.size and counts.max() > 0 else 1.0
        traces.append({"type": "scatterpolar", "r": [0.0, *([top] * len(theta)), 0.0], "theta": [lo, *theta.tolist(), hi], "fill": "toself",
                       "fillcolor": "rgba(230,57,70,0.25)", "line": {"color": "#e63946"}, "name": f"{lo:g}°–{hi:g}°"})  # fmt: skip
    return {"data": traces, "layout": {"height": 300, "margin": {"l": 30, "r": 30, "t": 20, "b": 20}, "showlegend": False,
                                       "polar": {"angularaxis": {"rotation": 0, "direction": "counterclockwise"}}}}  # fmt: skip
