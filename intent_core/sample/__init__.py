"""Deterministic generator of inD-format sample recordings (``python -m intent_core sample``).

Each location gets recordings whose traffic is simulated (see ``traffic``), a background image
drawn from the road geometry, the roadmap of the location and a truth file with every track's
real maneuver. All randomness comes from one seeded generator per recording.

The generator (``generator``) is imported on first use: the CLI reads the defaults below for its
flags, and a command such as ``label`` must not pay for the simulation's imports.
"""

from __future__ import annotations

import importlib
from typing import Any, Final

DEFAULT_SEED: Final[int] = 20240
DEFAULT_DURATION_S: Final[float] = 150.0
RECORDINGS_PER_LOCATION: Final[int] = 3
_GENERATOR_NAMES: Final[frozenset[str]] = frozenset(
    [
        "CROSSING_MARGIN_M",
        "DECIMALS",
        "GeneratedRecording",
        "MIN_TRACK_FRAMES",
        "TRUTH_COLUMNS",
        "generate_recording",
        "generate_sample",
        "load_truth",
        "sample_roadmap",
        "truth_filename",
        "write_recording",
    ]
)


def __getattr__(name: str) -> Any:
    if name in _GENERATOR_NAMES:
        return getattr(importlib.import_module("intent_core.sample.generator"), name)
    raise AttributeError(f"module 'intent_core.sample' has no attribute {name!r}")
