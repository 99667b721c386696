"""A plus-shaped toy junction and hand-written tracks through it, for the labelling rules' tests."""

from __future__ import annotations

import pandas as pd

from intent_core.roadmap import Roadmap


def box(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def plus_roadmap(transitions: list[dict] | None = None) -> Roadmap:
    """A plus-shaped toy junction: W_in drives east (heading 0), N_out north (90), E_out east, S_out south."""
    return Roadmap.from_dict(
        {
            "format": "intent-roadmap/1",
            "locationId": 1,
            "roads": [
                {"id": "W_in", "polygon": box(-50, -2, 2, 2), "heading": [330, 30]},
                {"id": "E_out", "polygon": box(-2, -2, 50, 2), "heading": [330, 30]},
                {"id": "N_out", "polygon": box(-2, -2, 2, 50), "heading": [60, 120]},
                {"id": "S_out", "polygon": box(-2, -50, 2, 2), "heading": [240, 300]},
            ],
            "transitions": transitions or [],
        }
    )


def tracks_of(rows: list[tuple[int, int, float, float, float]]) -> pd.DataFrame:
    frame = pd.DataFrame(rows, columns=["trackId", "frame", "xCenter", "yCenter", "heading"])
    return frame.sort_values(["trackId", "frame"]).reset_index(drop=True)


def drive(track_id: int, points: list[tuple[float, float, float]], first_frame: int = 0) -> list[tuple[int, int, float, float, float]]:
    return [(track_id, first_frame + i, x, y, h) for i, (x, y, h) in enumerate(points)]
