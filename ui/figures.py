"""Plotly figures of the app, built as plain dicts (fast: no per-trace validation in Python),
and what every map needs: its extent in dataset metres and its background as a data URI.

Playback's and Review's map is the browser player (:mod:`ui.player`); here are the charts under
it (a track's speed and heading, its intention probabilities). The Roads page's region map is
:mod:`ui.road_figures`.
"""

from __future__ import annotations

import base64
import contextlib
import hashlib
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import pandas as pd
from PIL import Image

from intent_core.data.recording import Recording
from intent_core.fileio import atomic_write_text
from intent_core.model.features import MANEUVER_CLASSES
from ui.map_style import INTENTION_COLOURS

BACKGROUND_MAX_WIDTH_PX: Final[int] = 1400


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


BACKGROUND_CACHE_VERSION: Final[int] = 1


@dataclass(frozen=True)
class MapBackground:
    """What the browser player draws under the agents: the background as a JPEG data URI (None
    without a readable image) and the map's extent in metres (x0, x1, y0, y1)."""

    uri: str | None
    extent_m: tuple[float, float, float, float]


def map_background(recording: Recording, cache_dir: Path | None) -> MapBackground:
    """The recording's :class:`MapBackground`, kept in ``cache_dir`` by the image file's path, size
    and modification time: decoding the PNG and encoding the JPEG took 40-55 ms of a new server's
    first page for a 1331x901 image, reading the entry back 0.5-0.8 ms. Only a readable image is kept
    (a broken one is decoded again, and says so again); a cache that cannot be written costs speed."""
    path = recording.background_path
    if path is None:
        return MapBackground(None, map_extent_m(recording))
    entry, key = None, None
    if cache_dir is not None:
        with contextlib.suppress(OSError):
            stat = path.stat()
            key = {"version": BACKGROUND_CACHE_VERSION, "file": str(path.resolve()), "size": stat.st_size, "mtime_ns": stat.st_mtime_ns}
            entry = cache_dir / "backgrounds" / f"{hashlib.sha1(key['file'].encode()).hexdigest()[:16]}.json"
            with contextlib.suppress(OSError, ValueError, KeyError, TypeError):
                kept = json.loads(entry.read_text(encoding="utf-8"))
                if kept["key"] == key and isinstance(kept["uri"], str):
                    shape = (int(kept["height_px"]), int(kept["width_px"]))
                    return MapBackground(kept["uri"], map_extent_m(recording, shape))
    uri = background_data_uri(recording)
    image = recording.background_image
    if uri is not None and image is not None and entry is not None:
        record = {"key": key, "uri": uri, "height_px": int(image.shape[0]), "width_px": int(image.shape[1])}
        with contextlib.suppress(OSError):
            atomic_write_text(entry, json.dumps(record))
    return MapBackground(uri, map_extent_m(recording))


def map_extent_m(recording: Recording, image_shape_px: tuple[int, int] | None = None) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) in metres: the background's extent (its (height, width) in pixels given, or
    read from the decoded image), else the tracks' bounds with a margin."""
    if image_shape_px is None and recording.background_image is not None:
        image_shape_px = recording.background_image.shape[:2]
    if image_shape_px is not None:
        m_per_px = recording.meta.background_m_per_px
        x0, y1 = recording.meta.background_origin_m
        return x0, x0 + image_shape_px[1] * m_per_px, y1 - image_shape_px[0] * m_per_px, y1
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


HEADING_AXIS_MIN_SPAN_DEG: Final[float] = 20.0


def heading_axis_range(heading_deg: np.ndarray) -> list[float] | None:
    """The heading axis: at least HEADING_AXIS_MIN_SPAN_DEG wide around the data, whole degrees,
    so a straight drive reads 282-302 rather than ticks like 291.995; None without data."""
    values = np.asarray(heading_deg, dtype=float)
    values = values[np.isfinite(values)]
    if not len(values):
        return None
    low, high = float(values.min()), float(values.max())
    if high - low < HEADING_AXIS_MIN_SPAN_DEG:
        middle = (low + high) / 2
        low, high = middle - HEADING_AXIS_MIN_SPAN_DEG / 2, middle + HEADING_AXIS_MIN_SPAN_DEG / 2
    return [float(np.floor(low)), float(np.ceil(high))]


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
            "yaxis2": {
                "title": {"text": "heading (°)"},
                "overlaying": "y",
                "side": "right",
                "tickformat": ".0f",
                "range": heading_axis_range(series["heading"].to_numpy()),
            },
            "yaxis3": {"domain": [0.86, 0.95], "visible": False, "range": [0, 1]},
            "legend": {"orientation": "h", "y": -0.3},
        },
    }


def probability_timeline_figure(
    timeline: pd.DataFrame,
    *,
    frame: int,
    event_frame: int | None,
    truth: str | None,
    frame_rate_hz: float,
    last_counted_frame: int | None = None,
) -> dict[str, Any]:
    """Predicted straight / left / right over a track's life against its labelled maneuver.

    After the event the prediction no longer counts (the maneuver is done): that part is shaded.
    ``last_counted_frame`` (the event minus the model's horizon) is the last window end that
    evaluation scores, marked with a dashed grey line."""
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
    if event_frame is not None and len(timeline):
        end_s = float(max(timeline["frame"].max(), event_frame)) / frame_rate_hz
        shapes.insert(
            0,
            {
                "type": "rect",
                "x0": event_frame / frame_rate_hz,
                "x1": end_s,
                "yref": "paper",
                "y0": 0,
                "y1": 1,
                "fillcolor": "rgba(120,120,130,0.18)",
                "line": {"width": 0},
                "layer": "below",
            },
        )
    title = f"labelled maneuver: {truth}" if truth else "no labelled maneuver"
    if last_counted_frame is not None:
        shapes.append(_vline(last_counted_frame / frame_rate_hz, "#555555", "dash"))
        title += " · dashed: last window end scored · shaded: after the event"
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
