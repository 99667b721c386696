"""VFA: which tracks are left out (vulnerable road users, parked cars) and which are kept."""

from __future__ import annotations

import numpy as np
import pandas as pd

from intent_core.labelling import exclusion_reasons


def _kinematic_track(track_id: int, x: np.ndarray, y: np.ndarray, frame_rate_hz: float = 25.0) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "trackId": track_id,
            "frame": np.arange(len(x)),
            "xCenter": x,
            "yCenter": y,
            "heading": 0.0,
            "xVelocity": np.gradient(x) * frame_rate_hz,
            "yVelocity": np.gradient(y) * frame_rate_hz,
        }
    )


def test_vfa_excludes_vrus_and_parked_cars_but_not_a_long_wait() -> None:
    frames = 3000
    t = np.arange(frames)
    rng = np.random.default_rng(0)
    parked_x = 5.0 + 0.03 * np.sin(t / 40.0) + rng.normal(0, 0.002, frames)
    # Drive 40 m, wait 30 s at the line, drive 40 m more.
    speed = np.concatenate([np.full(400, 10.0 / 25), np.zeros(750), np.full(400, 10.0 / 25)])
    waiting_x = np.cumsum(speed)
    tracks = pd.concat(
        [
            _kinematic_track(0, parked_x, np.zeros(frames)),
            _kinematic_track(1, waiting_x, np.zeros(len(waiting_x))),
            _kinematic_track(2, np.linspace(0, 30, 900), np.zeros(900)),
            _kinematic_track(3, np.linspace(0, 90, 600), np.zeros(600)),
            _kinematic_track(4, np.full(50, 3.0), np.zeros(50)),
        ]
    )
    meta = pd.DataFrame({"trackId": [0, 1, 2, 3, 4], "class": ["car", "car", "pedestrian", "bicycle", "truck_bus"]})
    reasons = exclusion_reasons(tracks, meta)
    assert reasons.to_dict() == {0: "stationary", 1: "", 2: "pedestrian", 3: "bicycle", 4: "stationary"}
