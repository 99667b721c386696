"""The names the model's settings can take, in a module that imports no torch: the CLI builds
its choices from here without paying for torch on ``--help`` or ``label``."""

from __future__ import annotations

from typing import Final

from intent_core.windows import SPLITS

ACTIVATIONS: Final[tuple[str, ...]] = ("relu", "tanh", "sigmoid")
MONITOR_VAL_LOSS: Final[str] = "val_loss"
MONITOR_VAL_MACRO_F1: Final[str] = "val_macro_f1"
MONITORS: Final[tuple[str, ...]] = (MONITOR_VAL_LOSS, MONITOR_VAL_MACRO_F1)
SCHEDULE_NONE: Final[str] = "none"
SCHEDULE_COSINE: Final[str] = "cosine"
SCHEDULES: Final[tuple[str, ...]] = (SCHEDULE_NONE, SCHEDULE_COSINE)
DEFAULT_PRESET_NAME: Final[str] = "paper"

__all__ = [
    "ACTIVATIONS", "DEFAULT_PRESET_NAME", "MONITORS", "MONITOR_VAL_LOSS", "MONITOR_VAL_MACRO_F1", "SCHEDULES", "SCHEDULE_COSINE",
    "SCHEDULE_NONE", "SPLITS",
]  # fmt: skip
