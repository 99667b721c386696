"""Plotly figures of the app, built as plain dicts (fast: no per-trace validation in Python).

The map uses dataset metres on both axes, with the background as a layout image placed by the
metre-to-pixel mapping, so clicks and hovers report real positions.
"""

from __future__ import annotations

import base64
import io
from typing import Any, Final

import numpy as np
import pandas as pd
from PIL import Image

from intent_core.data.recording import Recording
from intent_core.model.features import MANEUVER_CLASSES
from intent_core.model.inference import PROBABILITY_COLUMNS
from intent_core.playback import FrameAgents, box_outlines
from ui.map_style import INTENTION_COLOURS, agent_colour, intention_arrow_lines

BACKGROUND_MAX_WIDTH_PX: Final[int] = 1400
MAP_HEIGHT_PX: Final[int] = 640


def background_data_uri(recording: Recording) -> str | None:
    """The background as a JPEG data URI, downscaled for the browser; None without an image."""
    image = recording.background_image
    if image is None:
        return None
    picture = Image.fromarray(image)
    if picture.width > BACKGROUND_MAX_WIDTH_PX:
        picture = picture.resize((BACKGROUND_MAX_WIDTH_PX, round(picture.height * BACKGROUND_MAX_WIDTH_PX / picture.width)), Image.LANCZOS)
    buffer = io.BytesIO()
    picture.save(buffer, format="JPEG", quality=82)
    return "data:image/jpeg;base64," + base64.b64encode(buffer.getvalue()).decode()


def map_extent_m(recording: Recording) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) in metres: the background's extent, else the tracks' bounds with a margin."""
    image = recording.background_image
    if image is not None:
        m_per_px = recording.meta.background_m_per_px
        return 0.0, image.shape[1] * m_per_px, -image.shape[0] * m_per_px, 0.0
    tracks = recording.tracks
    if tracks.empty:
        return 0.0, 100.0, -100.0, 0.0
    margin = 5.0
    return (
        float(tracks["xCenter"].min()) - margin,
        float(tracks["xCenter"].max()) + margin,
        float(tracks["yCenter"].min()) - margin,
        float(tracks["yCenter"].max()) + margin,
    )


def _list(values: np.ndarray) -> list:
    """NaN-safe list for JSON (Plotly reads None as a gap)."""
    return [None if value != value else round(float(value), 3) for value in values]


def map_figure(
    recording: Recording,
    agents: FrameAgents,
    *,
    background: str | None,
    trails: tuple[np.ndarray, np.ndarray] | None = None,
    predictions: pd.DataFrame | None = None,
    selected_track: int | None = None,
    show_ids: bool = True,
    height_px: int = MAP_HEIGHT_PX,
) -> dict[str, Any]:
    """The playback map of one frame.

    ``predictions`` has trackId and p_straight/p_left/p_right per vehicle. The last trace holds one
    invisible marker per agent with the hover text and the trackId as customdata: clicking it
    selects the track.
    """
    x0, x1, y0, y1 = map_extent_m(recording)
    traces: list[dict[str, Any]] = []
    if trails is not None and len(trails[0]):
        traces.append(
            {
                "type": "scatter",
                "x": _list(trails[0]),
                "y": _list(trails[1]),
                "mode": "lines",
                "line": {"color": "rgba(255,255,255,0.55)", "width": 1.5},
                "hoverinfo": "skip",
                "showlegend": False,
                "name": "trails",
            }
        )
    vehicles = agents.subset(~agents.is_vru)
    vrus = agents.subset(agents.is_vru)
    for name in sorted(set(vehicles.agent_type)):
        of_class = vehicles.subset(vehicles.agent_type == name)
        xs, ys = box_outlines(of_class)
        colour = agent_colour(name)
        traces.append(
            {
                "type": "scatter",
                "x": _list(xs),
                "y": _list(ys),
                "mode": "lines",
                "fill": "toself",
                "fillcolor": colour,
                "line": {"color": "#111111", "width": 1},
                "hoverinfo": "skip",
                "name": name,
                "legendgroup": name,
            }
        )
    for name in sorted(set(vrus.agent_type)):
        of_class = vrus.subset(vrus.agent_type == name)
        traces.append(
            {
                "type": "scatter",
                "x": _list(of_class.x_m),
                "y": _list(of_class.y_m),
                "mode": "markers",
                "marker": {"size": 9, "color": agent_colour(name), "line": {"color": "#111111", "width": 1}},
                "hoverinfo": "skip",
                "name": name,
                "legendgroup": name,
            }
        )

    probability_text = np.full(len(agents), "", dtype=object)
    if predictions is not None and len(predictions):
        by_track = predictions.set_index("trackId")
        for name, xs, ys in intention_arrow_lines(vehicles, predictions):
            traces.append(
                {
                    "type": "scatter",
                    "x": _list(xs),
                    "y": _list(ys),
                    "mode": "lines",
                    "line": {"color": INTENTION_COLOURS[name], "width": 4},
                    "hoverinfo": "skip",
                    "name": f"→ {name}",
                    "legendgroup": "intent",
                }
            )
        lookup = {int(t): row for t, row in zip(by_track.index, by_track[list(PROBABILITY_COLUMNS)].to_numpy(), strict=True)}
        for i, track in enumerate(agents.track_id):
            if int(track) in lookup:
                p = lookup[int(track)]
                probability_text[i] = "<br>straight {:.0%} · left {:.0%} · right {:.0%}".format(*p)

    if selected_track is not None and selected_track in set(agents.track_id.tolist()):
        chosen = agents.subset(agents.track_id == selected_track)
        traces.append(
            {
                "type": "scatter",
                "x": _list(chosen.x_m),
                "y": _list(chosen.y_m),
                "mode": "markers",
                "marker": {"size": 26, "color": "rgba(0,0,0,0)", "line": {"color": "#ffffff", "width": 3}},
                "hoverinfo": "skip",
                "showlegend": False,
                "name": "selected",
            }
        )

    if show_ids and len(agents):
        traces.append(
            {
                "type": "scatter",
                "x": _list(agents.x_m),
                "y": _list(agents.y_m + 2.2),
                "mode": "text",
                "text": [str(int(t)) for t in agents.track_id],
                "textfont": {"color": "#ffffff", "size": 12, "family": "Arial Black"},
                "hoverinfo": "skip",
                "showlegend": False,
                "name": "ids",
            }
        )
    hover = [
        f"track {int(t)} · {c}<br>road {r}<br>{s:.1f} m/s · heading {h:.0f}°{' · excluded: ' + e if e else ''}{p}"
        for t, c, r, s, h, e, p in zip(
            agents.track_id,
            agents.agent_class,
            agents.road,
            agents.speed_mps,
            agents.heading_deg,
            agents.excluded,
            probability_text,
            strict=True,
        )
    ]
    traces.append(
        {
            "type": "scatter",
            "x": _list(agents.x_m),
            "y": _list(agents.y_m),
            "mode": "markers",
            "marker": {"size": 18, "color": "rgba(0,0,0,0.01)"},
            "customdata": [int(t) for t in agents.track_id],
            "hovertext": hover,
            "hoverinfo": "text",
            "showlegend": False,
            "name": "agents",
        }
    )

    layout: dict[str, Any] = {
        "height": height_px,
        "margin": {"l": 0, "r": 0, "t": 0, "b": 0},
        "xaxis": {"range": [x0, x1], "visible": False, "constrain": "domain"},
        "yaxis": {"range": [y0, y1], "visible": False, "scaleanchor": "x", "scaleratio": 1},
        "plot_bgcolor": "#5f7452",
        "legend": {"orientation": "h", "y": 0.01, "x": 0.01, "bgcolor": "rgba(255,255,255,0.7)"},
        "uirevision": "map",
        "dragmode": "pan",
        "clickmode": "event+select",
    }
    if background is not None:
        layout["images"] = [
            {
                "source": background,
                "xref": "x",
                "yref": "y",
                "x": x0,
                "y": y1,
                "sizex": x1 - x0,
                "sizey": y1 - y0,
                "sizing": "stretch",
                "layer": "below",
            }
        ]
    return {"data": traces, "layout": layout}


def track_series_figure(series: pd.DataFrame, *, frame: int, event_frame: int | None, frame_rate_hz: float) -> dict[str, Any]:
    """Speed and heading of one track over time, with its road labels as a coloured band,
    the event frame and the current frame marked."""
    time_s = (series["frame"] / frame_rate_hz).round(3).tolist()
    roads = series["road"].astype(str)
    road_codes, road_names = pd.factorize(roads)
    traces = [
        {"type": "scatter", "x": time_s, "y": series["speed"].round(3).tolist(), "name": "speed (m/s)", "yaxis": "y"},
        {"type": "scatter", "x": time_s, "y": series["heading"].round(2).tolist(), "name": "heading (°)", "yaxis": "y2"},
        {
            "type": "scatter",
            "x": time_s,
            "y": [0.5] * len(series),
            "mode": "markers",
            "yaxis": "y3",
            "name": "road",
            "marker": {"color": road_codes.tolist(), "colorscale": "Turbo", "symbol": "square", "size": 9},
            "text": roads.tolist(),
            "hovertemplate": "%{text}<extra>road</extra>",
            "showlegend": False,
        },
    ]
    shapes = _time_markers(frame, event_frame, frame_rate_hz)
    annotations = (
        [
            {
                "x": float(time_s[np.flatnonzero(road_codes == code)[0]]),
                "y": 1.0,
                "yref": "paper",
                "text": name,
                "showarrow": False,
                "font": {"size": 10},
                "xanchor": "left",
                "yanchor": "bottom",
            }
            for code, name in enumerate(road_names)
        ]
        if len(series)
        else []
    )
    return {
        "data": traces,
        "layout": {
            "height": 280,
            "margin": {"l": 50, "r": 50, "t": 30, "b": 35},
            "shapes": shapes,
            "annotations": annotations,
            "xaxis": {"title": {"text": "time (s)"}},
            "yaxis": {"title": {"text": "speed (m/s)"}, "domain": [0.0, 0.82]},
            "yaxis2": {"title": {"text": "heading (°)"}, "overlaying": "y", "side": "right"},
            "yaxis3": {"domain": [0.86, 0.95], "visible": False, "range": [0, 1]},
            "legend": {"orientation": "h", "y": -0.3},
        },
    }


def probability_timeline_figure(
    timeline: pd.DataFrame, *, frame: int, event_frame: int | None, truth: str | None, frame_rate_hz: float
) -> dict[str, Any]:
    """Predicted straight / left / right over a track's life against its labelled maneuver."""
    time_s = (timeline["frame"] / frame_rate_hz).round(3).tolist()
    traces = [
        {
            "type": "scatter",
            "x": time_s,
            "y": timeline[f"p_{name}"].round(4).tolist(),
            "name": name,
            "line": {"color": INTENTION_COLOURS[name], "width": 3 if name == truth else 1.5},
        }
        for name in MANEUVER_CLASSES
    ]
    shapes = _time_markers(frame, event_frame, frame_rate_hz)
    title = f"labelled maneuver: {truth}" if truth else "no labelled maneuver"
    return {
        "data": traces,
        "layout": {
            "height": 240,
            "margin": {"l": 50, "r": 20, "t": 30, "b": 35},
            "shapes": shapes,
            "title": {"text": title, "font": {"size": 13}},
            "xaxis": {"title": {"text": "time (s)"}},
            "yaxis": {"title": {"text": "probability"}, "range": [0, 1.02]},
            "legend": {"orientation": "h", "y": -0.35},
        },
    }


def _time_markers(frame: int, event_frame: int | None, frame_rate_hz: float) -> list[dict[str, Any]]:
    """The current frame (dotted) and the event frame (dashed red) as vertical lines, in seconds."""
    shapes = [_vline(frame / frame_rate_hz, "#111111", "dot")]
    if event_frame is not None:
        shapes.append(_vline(event_frame / frame_rate_hz, "#d00000", "dash"))
    return shapes


def _vline(x: float, colour: str, dash: str) -> dict[str, Any]:
    return {"type": "line", "x0": x, "x1": x, "yref": "paper", "y0": 0, "y1": 1, "line": {"color": colour, "width": 1.5, "dash": dash}}
