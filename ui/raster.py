"""Server-rendered playback frames (PIL), shown while a recording plays.

A browser redraws an interactive Plotly map far slower than it swaps an image, so playback streams
these frames and the page switches to the interactive map (hover, click to select) when paused.
Both draw the same things in the same colours.
"""

from __future__ import annotations

import io
from functools import cached_property
from typing import Final

import numpy as np
import pandas as pd
from PIL import Image, ImageDraw, ImageFont

from intent_core.data.recording import Recording
from intent_core.playback import FrameAgents, box_outlines
from ui.figures import map_extent_m
from ui.map_style import INTENTION_COLOURS, agent_colour, hex_to_rgb, intention_arrow_lines

FRAME_WIDTH_PX: Final[int] = 1100
JPEG_QUALITY: Final[int] = 80
STRIP_HEIGHT_PX: Final[int] = 150


class MapRenderer:
    """Draws frames of one recording at FRAME_WIDTH_PX wide, in the map's metre extent."""

    def __init__(self, recording: Recording, width_px: int = FRAME_WIDTH_PX) -> None:
        self.x0, self.x1, self.y0, self.y1 = map_extent_m(recording)
        self.width_px = width_px
        self.scale = width_px / (self.x1 - self.x0)
        self.height_px = max(1, round((self.y1 - self.y0) * self.scale))
        image = recording.background_image
        if image is None:
            self.background = Image.new("RGB", (self.width_px, self.height_px), (95, 116, 82))
        else:
            self.background = Image.fromarray(image).resize((self.width_px, self.height_px), Image.BILINEAR)

    @cached_property
    def font(self) -> ImageFont.ImageFont:
        try:
            return ImageFont.load_default(size=13)
        except TypeError:  # Pillow without FreeType
            return ImageFont.load_default()

    def to_px(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (np.asarray(x_m) - self.x0) * self.scale, (self.y1 - np.asarray(y_m)) * self.scale

    def _polylines(self, xs: np.ndarray, ys: np.ndarray) -> list[list[tuple[float, float]]]:
        """Split NaN-separated coordinates into point lists (pixels)."""
        u, v = self.to_px(xs, ys)
        breaks = np.flatnonzero(np.isnan(u))
        lines = []
        for piece_u, piece_v in zip(np.split(u, breaks), np.split(v, breaks), strict=True):
            keep = ~np.isnan(piece_u)
            if keep.sum() >= 2:
                lines.append(list(zip(piece_u[keep].tolist(), piece_v[keep].tolist(), strict=True)))
        return lines

    def render(
        self,
        agents: FrameAgents,
        *,
        trails: tuple[np.ndarray, np.ndarray] | None = None,
        predictions: pd.DataFrame | None = None,
        selected_track: int | None = None,
        show_ids: bool = True,
    ) -> bytes:
        """One frame as JPEG bytes."""
        frame = self.background.copy()
        draw = ImageDraw.Draw(frame)
        if trails is not None and len(trails[0]):
            for line in self._polylines(*trails):
                draw.line(line, fill=(235, 235, 235), width=2)
        vehicles = agents.subset(~agents.is_vru)
        for name in sorted(set(vehicles.agent_type)):
            of_class = vehicles.subset(vehicles.agent_type == name)
            colour = hex_to_rgb(agent_colour(name))
            for polygon in self._polylines(*box_outlines(of_class)):
                draw.polygon(polygon, fill=colour, outline=(17, 17, 17))
        vrus = agents.subset(agents.is_vru)
        u, v = self.to_px(vrus.x_m, vrus.y_m)
        for px, py, name in zip(u.tolist(), v.tolist(), vrus.agent_type, strict=True):
            draw.ellipse([px - 4, py - 4, px + 4, py + 4], fill=hex_to_rgb(agent_colour(name)), outline=(17, 17, 17))
        for name, xs, ys in intention_arrow_lines(vehicles, predictions):
            for line in self._polylines(xs, ys):
                draw.line(line, fill=hex_to_rgb(INTENTION_COLOURS[name]), width=4)
        if selected_track is not None:
            chosen = agents.subset(agents.track_id == selected_track)
            for px, py in zip(*(values.tolist() for values in self.to_px(chosen.x_m, chosen.y_m)), strict=True):
                draw.ellipse([px - 14, py - 14, px + 14, py + 14], outline=(255, 255, 255), width=3)
        if show_ids:
            u, v = self.to_px(agents.x_m, agents.y_m + 2.2)
            for px, py, track in zip(u.tolist(), v.tolist(), agents.track_id.tolist(), strict=True):
                draw.text((px, py), str(track), fill=(255, 255, 255), font=self.font, anchor="mm", stroke_width=2, stroke_fill=(30, 30, 30))
        buffer = io.BytesIO()
        frame.save(buffer, format="JPEG", quality=JPEG_QUALITY)
        return buffer.getvalue()


def timeline_strip(
    frames: np.ndarray,
    series: dict[str, np.ndarray],
    *,
    frame: int,
    event_frame: int | None,
    width_px: int = 1100,
    height_px: int = STRIP_HEIGHT_PX,
) -> bytes:
    """A compact chart of a few series (each scaled to its own range) over frames, with the current
    frame and the event frame marked; PNG bytes. Colours: speed grey, heading purple, p_* as on the map."""
    image = Image.new("RGB", (width_px, height_px), (255, 255, 255))
    draw = ImageDraw.Draw(image)
    if len(frames) < 2:
        buffer = io.BytesIO()
        image.save(buffer, format="PNG")
        return buffer.getvalue()
    first, last = float(frames[0]), float(frames[-1])
    margin = 6

    def x_of(values: np.ndarray | float) -> np.ndarray:
        return margin + (np.asarray(values, dtype=float) - first) / max(last - first, 1.0) * (width_px - 2 * margin)

    colours = {"speed": (90, 90, 90), "heading": (123, 44, 191), **{f"p_{n}": hex_to_rgb(c) for n, c in INTENTION_COLOURS.items()}}
    for name, values in series.items():
        values = np.asarray(values, dtype=float)
        low, high = (0.0, 1.0) if name.startswith("p_") else (float(np.nanmin(values)), float(np.nanmax(values)))
        y = height_px - margin - (values - low) / max(high - low, 1e-9) * (height_px - 2 * margin)
        draw.line(list(zip(x_of(frames).tolist(), y.tolist(), strict=True)), fill=colours.get(name, (0, 0, 0)), width=2)
    if event_frame is not None:
        ex = float(x_of(event_frame))
        draw.line([(ex, 0), (ex, height_px)], fill=(208, 0, 0), width=2)
    cx = float(x_of(frame))
    draw.line([(cx, 0), (cx, height_px)], fill=(17, 17, 17), width=1)
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return buffer.getvalue()
