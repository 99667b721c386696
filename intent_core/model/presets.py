"""Named training recipes: ``paper`` is the paper exactly; ``best`` is this project's own on known
junctions; ``transfer`` is for junctions a model never saw (it needs each location's roadmap).

A preset is a whole :class:`~intent_core.model.settings.ModelSettings`. The CLI and the Models
page start from one and let the user override any setting.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from intent_core.model.features import ENCODING_JUNCTION, ENCODING_RELATIVE_FOURIER
from intent_core.model.settings import (
    DEFAULT_PRESET_NAME,
    MONITOR_VAL_MACRO_F1,
    NORMALISATION_QUANTILE,
    SCHEDULE_COSINE,
    ArchitectureConfig,
    ModelSettings,
    TrainConfig,
    WindowConfig,
)


@dataclass(frozen=True)
class Preset:
    """A named recipe with a one-line summary."""

    name: str
    summary: str
    settings: ModelSettings


PRESETS: Final[dict[str, Preset]] = {
    "paper": Preset(
        name="paper",
        summary="the paper exactly: 11 features, 0.8 s windows every 0.48 s, 3x128 relu LSTM, Adam 1e-3, batch 32, 50 epochs",
        settings=ModelSettings(),
    ),
    "best": Preset(
        name="best",
        summary=(
            "heading as sin/cos, the motion relative to the window's last frame and the position as sin/cos at 3-48 m "
            "wavelengths; windows every 0.16 s; dropout 0.2; early stopping on the validation macro-F1; the mean of 3 seeds"
        ),
        settings=ModelSettings(
            window=WindowConfig(encoding=ENCODING_RELATIVE_FOURIER, stride_frames=4),
            architecture=ArchitectureConfig(dropout=0.2),
            training=TrainConfig(patience=12, monitor=MONITOR_VAL_MACRO_F1, ensemble=3),
        ),
    ),
    "transfer": Preset(
        name="transfer",
        summary=(
            "for junctions it never saw: no absolute position or heading, only the vehicle-frame motion, where the vehicle is "
            "on its entry road (how far from the junction's centre, and across it from the line its traffic drives, not from the "
            "polygon as drawn) and which ways lead out "
            "(from the location's roadmap), through the training quantiles (values beyond "
            "them saturate, and each also cut into 8 bins of them); 1.6 s windows every 0.32 s; one tanh LSTM layer of 32 units, "
            "30% of each training window's inputs hidden, the windows within 3 s of their event weighted 5; "
            "Adam 0.002 with a cosine schedule, batch 64, early stopping on the validation macro-F1; the mean of 3 seeds, "
            "with gradient-boosted trees fitted on the same inputs giving 30% of the probabilities; each training recording "
            "read twice, as recorded and with a tracker's errors added (measurement noise 1), so it reads measured tracks too"
        ),
        settings=ModelSettings(
            window=WindowConfig(feature_set="centred", encoding=ENCODING_JUNCTION, window_frames=40, stride_frames=8),
            architecture=ArchitectureConfig(layers=1, units=32, activation="tanh", dropout=0.1, input_bins=8, input_dropout=0.3),
            training=TrainConfig(
                epochs=30,
                batch_size=64,
                learning_rate=0.002,
                lr_schedule=SCHEDULE_COSINE,
                patience=8,
                monitor=MONITOR_VAL_MACRO_F1,
                ensemble=3,
                normalisation=NORMALISATION_QUANTILE,
                near_event_weight=5.0,
                trees_weight=0.3,
                measurement_noise=1.0,
            ),
        ),
    ),
}
DEFAULT_PRESET: Final[str] = DEFAULT_PRESET_NAME


def get_preset(name: str) -> Preset:
    """The preset called ``name``; ValueError naming the presets otherwise."""
    if name not in PRESETS:
        raise ValueError(f"Unknown preset {name!r} (the presets are {', '.join(PRESETS)}).")
    return PRESETS[name]
