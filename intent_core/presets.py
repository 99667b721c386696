"""Named training recipes: ``paper`` is the paper exactly; ``best`` is this project's own.

A preset is a window, an architecture and training settings. The CLI and the Models page start
from one and let the user override any field.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Final

from intent_core.features import ENCODING_RELATIVE_FOURIER
from intent_core.model_settings import DEFAULT_PRESET_NAME, MONITOR_VAL_MACRO_F1
from intent_core.training import TrainConfig
from intent_core.windows import WindowConfig


@dataclass(frozen=True)
class Preset:
    name: str
    summary: str
    window: WindowConfig
    architecture: dict[str, Any] = field(default_factory=dict)
    training: TrainConfig = field(default_factory=TrainConfig)


PAPER_ARCHITECTURE: Final[dict[str, Any]] = {"layers": 3, "units": 128, "activation": "relu"}

PRESETS: Final[dict[str, Preset]] = {
    "paper": Preset(
        name="paper",
        summary="the paper exactly: 11 features, 0.8 s windows every 0.48 s, 3x128 relu LSTM, Adam 1e-3, batch 32, 50 epochs",
        window=WindowConfig(),
        architecture=dict(PAPER_ARCHITECTURE),
        training=TrainConfig(),
    ),
    "best": Preset(
        name="best",
        summary=(
            "heading as sin/cos, the motion relative to the window's last frame and the position as sin/cos at 3-48 m "
            "wavelengths; windows every 0.16 s; dropout 0.2; early stopping on the validation macro-F1; the mean of 3 seeds"
        ),
        window=WindowConfig(encoding=ENCODING_RELATIVE_FOURIER, stride_frames=4),
        architecture={**PAPER_ARCHITECTURE, "dropout": 0.2},
        training=TrainConfig(patience=12, monitor=MONITOR_VAL_MACRO_F1, ensemble=3),
    ),
}
DEFAULT_PRESET: Final[str] = DEFAULT_PRESET_NAME


def get_preset(name: str) -> Preset:
    if name not in PRESETS:
        raise ValueError(f"Unknown preset {name!r} (the presets are {', '.join(PRESETS)}).")
    return PRESETS[name]
