"""Measurement noise for training recordings (#28): a tracker's errors on an exact recording.

The generated recordings are exact. Each vehicle's heading is the direction it drives, so its
lateral velocity (``latVelocity``, the velocity across its heading) is 0 on 81% of the rows of a
car, and its heading, position and accelerations carry no error at all. A drone tracker measures
the heading from the box it fits and the velocity from the positions it tracks, so on a real
recording the two never agree exactly: ``latVelocity`` is the speed times the heading's error,
tenths of a metre a second. A model trained on exact recordings takes every such value for one it
never saw: on the sample's test recordings, white noise of 0.02 m/s on ``latVelocity`` alone took
the model shipped before from 1.000 to 0.451 within 3 s of the event (``benchmarks/bench_noise``).

:func:`with_measurement_noise` gives a recording the errors a tracker makes: the position off by
a slow wander and a little white noise, the heading by a bias that each track keeps and white
noise, the velocities and accelerations by white noise, and their components along and across
the vehicle (``lon*``, ``lat*``) taken again from the world components and the measured heading,
as inD defines them. Each track draws its own level, uniform between 0 and the ``scale`` given,
so a model trained on the result sees nearly exact and measured tracks and every level between.
Training reads each recording twice, as recorded and measured (``DataSpec.training_labelled``):
on the measured copy alone a model lost 0.03-0.09 on exact recordings (one network, 2 seeds). The
largest errors (``scale`` 1) are what a tracker is credited with, not a fit to any recording: a
drone dataset's positions within a decimetre, its headings within a degree or two.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Final

import numpy as np

from intent_core.data.recording import Recording, track_runs

POSITION_WANDER_M: Final[float] = 0.10
"""Deviation of the slow wander of a track's position at level 1, per axis (m)."""
WANDER_PERIOD_S: Final[tuple[float, float]] = (2.0, 8.0)
"""The range of the wander's periods (s): two sines a track and axis, each its own period and phase."""
POSITION_WHITE_M: Final[float] = 0.02
"""Deviation of the frame-to-frame position error at level 1, per axis (m)."""
HEADING_BIAS_DEG: Final[float] = 1.5
"""Deviation of the heading's error that a track keeps throughout at level 1 (degrees)."""
HEADING_WHITE_DEG: Final[float] = 0.5
"""Deviation of the frame-to-frame heading error at level 1 (degrees)."""
VELOCITY_WHITE_MPS: Final[float] = 0.05
"""Deviation of the velocity's frame-to-frame error at level 1, per axis (m/s)."""
ACCELERATION_WHITE_MPS2: Final[float] = 0.2
"""Deviation of the acceleration's frame-to-frame error at level 1, per axis (m/s^2)."""


def with_measurement_noise(recording: Recording, scale: float, seed: int, spread: bool = True) -> Recording:
    """``recording`` as a tracker would have measured it: every track's columns with errors of a
    level drawn for that track, uniform in [0, ``scale``] (see the module's constants for level 1);
    without ``spread``, every track's level is ``scale`` (a recording measured that well).
    ``scale`` 0 returns the recording itself. The same recording, scale and seed give the same
    errors; tracks, frames and every other column are unchanged, and so are the labels (the
    maneuvers happened as they did)."""
    if scale <= 0.0:
        return recording
    tracks = recording.tracks
    rows = len(tracks)
    if rows == 0:
        return recording
    rng = np.random.default_rng([seed, recording.recording_id])
    starts, ends = track_runs(tracks["trackId"].to_numpy())
    count = len(starts)
    # Each row's track number, for the per-track draws: (rows,).
    track_of = np.repeat(np.arange(count), ends - starts + 1)
    level = (rng.uniform(0.0, scale, count) if spread else np.full(count, scale))[track_of]
    time_s = tracks["frame"].to_numpy(dtype=np.float64) / recording.meta.frame_rate_hz
    noisy = tracks.copy()

    for axis in ("xCenter", "yCenter"):
        wander = np.zeros(rows)
        for _ in range(2):
            period_s = rng.uniform(*WANDER_PERIOD_S, count)[track_of]
            phase = rng.uniform(0.0, 2.0 * np.pi, count)[track_of]
            wander += np.sin(2.0 * np.pi * time_s / period_s + phase)
        # Two unit sines of random phase have a deviation of 1 together.
        error_m = level * (POSITION_WANDER_M * wander + rng.normal(0.0, POSITION_WHITE_M, rows))
        noisy[axis] = tracks[axis].to_numpy(dtype=np.float64) + error_m

    heading_error_deg = level * (rng.normal(0.0, HEADING_BIAS_DEG, count)[track_of] + rng.normal(0.0, HEADING_WHITE_DEG, rows))
    heading_deg = np.mod(tracks["heading"].to_numpy(dtype=np.float64) + heading_error_deg, 360.0)
    noisy["heading"] = heading_deg.astype(tracks["heading"].dtype)
    cos_h, sin_h = np.cos(np.radians(heading_deg)), np.sin(np.radians(heading_deg))

    for kind, deviation in (("Velocity", VELOCITY_WHITE_MPS), ("Acceleration", ACCELERATION_WHITE_MPS2)):
        names = (f"x{kind}", f"y{kind}")
        if not all(name in tracks.columns for name in names):
            continue
        x = tracks[names[0]].to_numpy(dtype=np.float64) + level * rng.normal(0.0, deviation, rows)
        y = tracks[names[1]].to_numpy(dtype=np.float64) + level * rng.normal(0.0, deviation, rows)
        measured = {names[0]: x, names[1]: y, f"lon{kind}": x * cos_h + y * sin_h, f"lat{kind}": -x * sin_h + y * cos_h}
        for name, values in measured.items():
            if name in tracks.columns:
                noisy[name] = values.astype(tracks[name].dtype)
    return replace(recording, tracks=noisy)
