"""Every setting of a model, defined once: the window, the architecture and the training.

Each config is a frozen dataclass with ``to_dict``/``from_dict`` (the model's config.json) whose
fields carry their own label, help text, CLI flag, choices and bounds. The CLI builds its flags,
the Models page its form and the ablation its variants from these definitions
(:func:`settings_of`), so a new setting is one field here. This module imports no torch: the CLI
builds its choices from here without paying for torch on ``--help`` or ``label``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from typing import Any, ClassVar, Final, TypeVar

import numpy as np

from intent_core.model.features import (
    DEFAULT_FEATURE_SET,
    ENCODING_RAW,
    ENCODINGS,
    FEATURE_SETS,
    encode_windows,
    encoded_names,
    feature_columns,
    needs_roadmap,
)
from intent_core.model.metrics import NEAR_EVENT_S

ACTIVATIONS: Final[tuple[str, ...]] = ("relu", "tanh", "sigmoid")
MONITOR_VAL_LOSS: Final[str] = "val_loss"
MONITOR_VAL_MACRO_F1: Final[str] = "val_macro_f1"
MONITORS: Final[tuple[str, ...]] = (MONITOR_VAL_LOSS, MONITOR_VAL_MACRO_F1)
SCHEDULE_NONE: Final[str] = "none"
SCHEDULE_COSINE: Final[str] = "cosine"
SCHEDULES: Final[tuple[str, ...]] = (SCHEDULE_NONE, SCHEDULE_COSINE)
SPLIT_BY_TRACK: Final[str] = "track"
SPLIT_RANDOM_WINDOW: Final[str] = "random-window"
SPLITS: Final[tuple[str, ...]] = (SPLIT_BY_TRACK, SPLIT_RANDOM_WINDOW)
NORMALISATION_STANDARD: Final[str] = "standard"
"""Per-feature mean and standard deviation (the paper)."""
NORMALISATION_QUANTILE: Final[str] = "quantile"
"""Each feature first mapped through its training quantiles onto [0, 1], then standardised: a
value beyond the training range saturates at the range's end instead of growing without bound.
At a junction a model never saw, distances and offsets fall outside what it trained on, and a
network extrapolates them linearly where trees (which split on thresholds) stay put."""
NORMALISATIONS: Final[tuple[str, ...]] = (NORMALISATION_STANDARD, NORMALISATION_QUANTILE)
DEFAULT_PRESET_NAME: Final[str] = "paper"
PAPER_FRAME_RATE_HZ: Final[float] = 25.0
"""The rate the paper's window counts refer to (inD's); a model's own rate is its training data's."""
# Bounds of a model: well above every variant of the paper, low enough that a hostile config.json
# cannot make the app allocate gigabytes before the weights are even read.
MAX_LAYERS: Final[int] = 8
MAX_UNITS: Final[int] = 1024
MAX_INPUT_SIZE: Final[int] = 1024
"""The network's inputs at most: the window's features, times 1 + ``input_bins`` with binned inputs."""
MAX_INPUT_BINS: Final[int] = 32
MAX_ENSEMBLE: Final[int] = 8
MAX_FRAME_RATE_HZ: Final[float] = 1000.0
MIN_FRAME_RATE_HZ: Final[float] = 0.1
MAX_WINDOW_S: Final[float] = 10.0
"""The longest window and stride a model may hold, as the settings offer them (bounds a config
file read from disk too: a million-frame window would allocate gigabytes on load)."""
MAX_HORIZON_S: Final[float] = 10.0
MAX_CLASSES: Final[int] = 16


@dataclass(frozen=True)
class Setting:
    """One user-facing setting: what the CLI flag, the form field and the help text are made of.

    ``kind`` is int, float, bool or str; ``optional`` means None is allowed (shown as 0 = off in
    a form); a bool whose default is True gets a ``--no-...`` flag.
    """

    name: str
    label: str
    help: str
    kind: type
    default: Any
    flag: str
    choices: tuple[str, ...] | None = None
    minimum: float | None = None
    maximum: float | None = None
    step: float | None = None
    optional: bool = False


def setting(
    default: Any,
    *,
    label: str,
    help: str,
    kind: type | None = None,
    flag: str | None = None,
    choices: tuple[str, ...] | None = None,
    minimum: float | None = None,
    maximum: float | None = None,
    step: float | None = None,
) -> Any:
    """A dataclass field that is also a user-facing setting (see :class:`Setting`)."""
    meta = {
        "label": label,
        "help": help,
        "kind": kind,
        "flag": flag,
        "choices": choices,
        "minimum": minimum,
        "maximum": maximum,
        "step": step,
    }
    return field(default=default, metadata={"setting": meta})


def _setting_of(name: str, default: Any, meta: dict[str, Any]) -> Setting:
    kind = meta["kind"] or type(default)
    return Setting(
        name=name,
        label=meta["label"],
        help=meta["help"],
        kind=kind,
        default=default,
        flag=meta["flag"] or ("--no-" if kind is bool and default is True else "--") + name.replace("_", "-"),
        choices=meta["choices"],
        minimum=meta["minimum"],
        maximum=meta["maximum"],
        step=meta["step"],
        optional=default is None,
    )


def settings_of(config: type[Any] | Any) -> tuple[Setting, ...]:
    """The user-facing settings of a config class (or instance), in definition order."""
    config_type = config if isinstance(config, type) else type(config)
    found = [
        _setting_of(item.name, item.default if item.default is not MISSING else None, item.metadata["setting"])
        for item in fields(config_type)
        if "setting" in item.metadata
    ]
    return tuple(found) + tuple(getattr(config_type, "DERIVED_SETTINGS", ()))


ConfigT = TypeVar("ConfigT", "WindowConfig", "ArchitectureConfig", "TrainConfig")


def check_bounds(config: Any) -> None:
    """Every setting of ``config`` within its own ``choices``, ``minimum`` and ``maximum`` (the ones
    the form and the flags show: each bound is stated once, on its field) and of its kind; ValueError
    naming the first that is not. An optional setting (default None) may be None."""
    for item in settings_of(config):
        if item.name in ("window_s", "stride_s"):
            continue  # derived: checked as the frames they become
        value = getattr(config, item.name)
        if value is None:
            if item.optional:
                continue
            raise ValueError(f"{item.name} must be set, got None")
        if item.choices is not None:
            if value not in item.choices:
                raise ValueError(f"{item.name} must be one of {', '.join(item.choices)}, got {value!r}")
            continue
        if item.kind is bool:
            if not isinstance(value, bool):
                raise ValueError(f"{item.name} must be true or false, got {value!r}")
            continue
        wanted = int if item.kind is int else int | float
        if isinstance(value, bool) or not isinstance(value, wanted):
            raise ValueError(f"{item.name} must be {'an integer' if item.kind is int else 'a number'}, got {value!r}")
        low = -math.inf if item.minimum is None else item.minimum
        high = math.inf if item.maximum is None else item.maximum
        if not low <= value <= high:  # NaN fails too
            raise ValueError(f"{item.name} must be {low:g} to {high:g}, got {value}")


def _from_known_keys(cls: type[ConfigT], data: dict[str, Any]) -> ConfigT:
    """A config from a dict, ignoring keys it does not know (newer or older files)."""
    known = {item.name for item in fields(cls)}
    return cls(**{key: value for key, value in data.items() if key in known})


def _window_frames(window_s: float, stride_s: float, frame_rate_hz: float) -> tuple[int, int]:
    """Window and stride in seconds as whole frames at ``frame_rate_hz`` (at least one each);
    ValueError unless both are positive."""
    if not window_s > 0 or not stride_s > 0:
        raise ValueError(f"window_s and stride_s must be positive, got {window_s} and {stride_s}")
    return max(1, round(window_s * frame_rate_hz)), max(1, round(stride_s * frame_rate_hz))


_REQUIRED_WINDOW_KEYS: Final[tuple[str, ...]] = ("feature_set", "window_frames", "stride_frames", "horizon_s")
_FIELD_TYPES: Final[dict[str, Callable[[Any], Any]]] = {"str": str, "int": int, "float": float, "bool": bool}


@dataclass(frozen=True)
class WindowConfig:
    """How windows are cut. Serialised into each model's config.json.

    Window and stride are stored in frames at ``frame_rate_hz`` and set in seconds (the paper's
    0.8 s and 0.48 s are 20 and 12 frames at inD's 25 Hz).
    """

    feature_set: str = setting(
        DEFAULT_FEATURE_SET, label="Feature set", help="which inD columns the model reads (paper: 11; junction adds the junction-relative columns, entry the entry road and which exits exist, traffic the same with the offset from the entry road's traffic, centred that with the distances from the junction's centre; all four need the roadmap)",
        flag="--features",
        choices=tuple(FEATURE_SETS),
    )  # fmt: skip
    window_frames: int = 20
    stride_frames: int = 12
    horizon_s: float = setting(
        2.0,
        label="Horizon (s)",
        help="windows end at least this long before the event (paper: 2.0)",
        minimum=0.0,
        maximum=MAX_HORIZON_S,
        step=0.5,
    )
    encoding: str = setting(
        ENCODING_RAW, label="Encoding", choices=ENCODINGS,
        help="raw: the columns as they are (paper); relative: heading as sin/cos and the motion relative to the window's last "
        "frame; relative_fourier: relative plus the position as sin/cos at 3-48 m wavelengths; junction: only what moves with "
        "the junction (vehicle-frame motion and the junction-relative columns)",
    )  # fmt: skip
    frame_rate_hz: float = PAPER_FRAME_RATE_HZ
    """The rate the frame counts refer to: the model's rate (data at another rate is resampled)."""

    DERIVED_SETTINGS: ClassVar[tuple[Setting, ...]] = (
        Setting("window_s", "Window (s)", "window length in seconds (paper: 0.8 = 20 frames at 25 Hz)", float, 0.8, "--window-s",
                minimum=0.04, maximum=10.0, step=0.04),
        Setting("stride_s", "Stride (s)", "stride between windows in seconds (paper: 0.48)", float, 0.48, "--stride-s",
                minimum=0.04, maximum=10.0, step=0.04),
    )  # fmt: skip

    def __post_init__(self) -> None:
        if not MIN_FRAME_RATE_HZ <= self.frame_rate_hz <= MAX_FRAME_RATE_HZ:
            raise ValueError(f"frame_rate_hz must be between {MIN_FRAME_RATE_HZ:g} and {MAX_FRAME_RATE_HZ:g}, got {self.frame_rate_hz}")
        check_bounds(self)
        feature_columns(self.feature_set)
        encoded_names(self.columns, self.encoding)
        # Whole frames up to MAX_WINDOW_S (the settings' own maximum, rounded up to a frame).
        most_frames = math.ceil(MAX_WINDOW_S * self.frame_rate_hz)
        if not 1 <= self.window_frames <= most_frames:
            raise ValueError(f"window_frames must be between 1 and {most_frames} ({MAX_WINDOW_S:g} s), got {self.window_frames}")
        if not 1 <= self.stride_frames <= most_frames:
            raise ValueError(f"stride_frames must be between 1 and {most_frames} ({MAX_WINDOW_S:g} s), got {self.stride_frames}")

    @property
    def columns(self) -> tuple[str, ...]:
        """The recording columns a window is cut from."""
        return feature_columns(self.feature_set)

    @property
    def needs_roadmap(self) -> bool:
        """Whether the windows read the location's roadmap (the junction-relative columns)."""
        return needs_roadmap(self.columns)

    @property
    def input_names(self) -> tuple[str, ...]:
        """The network's inputs, in order (the columns after the encoding)."""
        return encoded_names(self.columns, self.encoding)

    def encode(self, features: np.ndarray) -> np.ndarray:
        """Raw windows (N, W, len(columns)) -> network inputs (N, W, len(input_names)), unstandardised."""
        return encode_windows(features, self.columns, self.encoding)

    @property
    def window_s(self) -> float:
        """The window's length in seconds."""
        return self.window_frames / self.frame_rate_hz

    @property
    def stride_s(self) -> float:
        """The stride between windows in seconds."""
        return self.stride_frames / self.frame_rate_hz

    @classmethod
    def from_seconds(
        cls, window_s: float, stride_s: float, horizon_s: float, frame_rate_hz: float = PAPER_FRAME_RATE_HZ, **fields: Any
    ) -> WindowConfig:
        """Window and stride in seconds (the paper's 0.8 s and 0.48 s), as frames at ``frame_rate_hz``."""
        window_frames, stride_frames = _window_frames(window_s, stride_s, frame_rate_hz)
        return cls(window_frames=window_frames, stride_frames=stride_frames, horizon_s=horizon_s, frame_rate_hz=frame_rate_hz, **fields)

    def with_values(self, **values: Any) -> WindowConfig:
        """This window with settings changed by name; ``window_s``/``stride_s`` are seconds. Every
        other field is kept as it is (``dataclasses.replace``: a new field can never be dropped)."""
        seconds = {name: values.pop(name) for name in ("window_s", "stride_s") if name in values}
        changed = replace(self, **values)
        if not seconds:
            return changed
        window_s, stride_s = seconds.get("window_s", changed.window_s), seconds.get("stride_s", changed.stride_s)
        window_frames, stride_frames = _window_frames(window_s, stride_s, changed.frame_rate_hz)
        return replace(changed, window_frames=window_frames, stride_frames=stride_frames)

    def at_frame_rate(self, frame_rate_hz: float) -> WindowConfig:
        """The same window, stride and horizon in seconds, counted in frames at ``frame_rate_hz``."""
        if frame_rate_hz == self.frame_rate_hz:
            return self
        window_frames, stride_frames = _window_frames(self.window_s, self.stride_s, frame_rate_hz)
        return replace(self, window_frames=window_frames, stride_frames=stride_frames, frame_rate_hz=frame_rate_hz)

    def horizon_frames(self, frame_rate_hz: float) -> int:
        """The horizon in frames at ``frame_rate_hz``."""
        return int(round(self.horizon_s * frame_rate_hz))

    def to_dict(self) -> dict[str, Any]:
        """The config.json form (frames, plus the seconds for a reader)."""
        return {**asdict(self), "window_s": self.window_s, "stride_s": self.stride_s}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> WindowConfig:
        """Inverse of :meth:`to_dict`, field by field (a field a file lacks takes its default:
        models saved before encodings and rates are raw and 25 Hz). The frames and the horizon
        are required; seconds are derived, never read."""
        missing = [name for name in _REQUIRED_WINDOW_KEYS if name not in data]
        if missing:
            raise KeyError(missing[0])
        values = {item.name: _FIELD_TYPES[str(item.type)](data[item.name]) for item in fields(cls) if item.name in data}
        return cls(**values)


@dataclass(frozen=True)
class ArchitectureConfig:
    """The LSTM's shape, apart from its input size (which the window's encoding decides)."""

    layers: int = setting(3, label="LSTM layers", help="stacked LSTM layers (paper: 3)", minimum=1, maximum=MAX_LAYERS)
    units: int = setting(128, label="Units", help="units per layer (paper: 128)", minimum=4, maximum=MAX_UNITS, step=4)
    activation: str = setting("relu", label="Activation", help="cell activation (paper: relu)", choices=ACTIVATIONS)
    bidirectional_first: bool = setting(False, label="Bidirectional first layer", help="bidirectional first layer", flag="--bidirectional")
    dropout: float = setting(0.0, label="Dropout", help="dropout between layers (paper: 0)", minimum=0.0, maximum=0.9, step=0.05)
    input_dropout: float = setting(
        0.0, label="Input dropout", minimum=0.0, maximum=0.9, step=0.05,
        help="in training, the share of a window's inputs hidden (each input for the whole window, with its bins), "
        "so the network cannot lean on one alone (0 = off)",
    )  # fmt: skip
    l2: float = setting(0.0, label="L2", help="L2 regularisation factor on the kernels (paper: 0)", minimum=0.0, maximum=1.0)
    exit_mask: bool = setting(
        False,
        label="Mask maneuvers without an exit",
        help="junction inputs only: the LSTM does not read which exits there are; a maneuver with no exit road that way gets no probability",
    )
    input_bins: int = setting(
        0, label="Input bins (quantile inputs)", minimum=0, maximum=MAX_INPUT_BINS,
        help="with the quantile normalisation: each input also as N piecewise-linear bins of its training quantiles, "
        "thresholds the network reads as trees split on them (0 = off)",
    )  # fmt: skip

    def __post_init__(self) -> None:
        check_bounds(self)

    def with_values(self, **values: Any) -> ArchitectureConfig:
        """This architecture with settings changed by name."""
        return replace(self, **values)

    def to_dict(self) -> dict[str, Any]:
        """Plain values by field name."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ArchitectureConfig:
        """Inverse of :meth:`to_dict`; unknown keys (such as a network's input_size) are ignored."""
        return _from_known_keys(cls, data)


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings; serialised into the model's config.json."""

    epochs: int = setting(50, label="Epochs", help="epochs (paper: 50)", minimum=1, maximum=500)
    batch_size: int = setting(32, label="Batch size", help="windows per batch (paper: 32)", minimum=2, maximum=4096)
    learning_rate: float = setting(
        1e-3, label="Learning rate", help="Adam learning rate (paper: 0.001)", flag="--lr", minimum=1e-5, maximum=1.0
    )
    seed: int = setting(0, label="Seed", help="random seed (default 0)", minimum=0, maximum=10_000)
    val_fraction: float = setting(
        0.2, label="Validation share", help="share of the training tracks for validation (default 0.2)", minimum=0.0, maximum=0.9, step=0.05
    )
    split: str = setting(
        SPLIT_BY_TRACK, label="Train/val split", choices=SPLITS,
        help="'track' keeps each track on one side (default); 'random-window' is the paper's leaky split",
    )  # fmt: skip
    balance: bool = setting(
        True,
        label="Undersample the majority class",
        help="undersample the majority class of the training windows (paper: yes; --no-balance keeps it whole)",
    )
    patience: int | None = setting(
        None, label="Early stopping patience (0 = off)", kind=int, minimum=0, maximum=100,
        help="early stopping after N epochs without a better validation score",
    )  # fmt: skip
    device: str = "auto"
    class_weights: bool = setting(
        False, label="Class weights instead of undersampling", help="weight the loss by inverse class frequency instead of undersampling"
    )
    monitor: str = setting(
        MONITOR_VAL_LOSS, label="Early stopping on", help="what early stopping follows (default val_loss)", choices=MONITORS
    )
    lr_schedule: str = setting(SCHEDULE_NONE, label="Learning-rate schedule", help="none (paper) or cosine", choices=SCHEDULES)
    ensemble: int = setting(
        1, label="Ensemble (models)", minimum=1, maximum=MAX_ENSEMBLE,
        help="train N models (seeds seed..seed+N-1, each its own train/val split) and average them (paper: 1)",
    )  # fmt: skip
    normalisation: str = setting(
        NORMALISATION_STANDARD, label="Input normalisation", choices=NORMALISATIONS,
        help="standard: mean and deviation (paper); quantile: through the training quantiles first, so values beyond them saturate",
    )  # fmt: skip
    distill: float = setting(
        0.0, label="Learn from the trees (share)", minimum=0.0, maximum=0.9, step=0.05,
        help="share of each training window's target taken from trees fitted on the other training locations (0 = off; see model/distill.py)",
    )  # fmt: skip
    near_event_weight: float = setting(
        1.0, label="Weight of the windows near the event", minimum=1.0, maximum=20.0, step=0.5,
        help=f"each training window ending within {NEAR_EVENT_S:g} s of its event counts this many times in the loss (default 1: all alike)",
    )  # fmt: skip
    trees_weight: float = setting(
        0.0, label="Trees in the ensemble (weight)", minimum=0.0, maximum=0.9, step=0.05,
        help="the share of the model's probabilities given by gradient-boosted trees fitted on its own inputs, "
        "beside its networks' mean (0 = the networks alone)",
    )  # fmt: skip
    measurement_noise: float = setting(
        0.0, label="Measurement noise (level)", minimum=0.0, maximum=3.0, step=0.25,
        help="in training, each recording also a second time with a tracker's errors on every track's positions, heading, "
        "velocities and accelerations, at a level drawn per track up to this (1: a position within a decimetre, a heading "
        "within a degree or two; see model/noise.py), so a model of exact recordings also reads measured ones (0 = off)",
    )  # fmt: skip

    def __post_init__(self) -> None:
        check_bounds(self)
        if self.patience == 0:  # the form's and the flag's 0 is stored as None (with_values)
            raise ValueError("patience must be at least 1 (None: no early stopping), got 0")

    def with_values(self, **values: Any) -> TrainConfig:
        """These settings changed by name. Class weights replace undersampling unless ``balance``
        is given too; a patience of 0 means no early stopping."""
        if values.get("class_weights") and "balance" not in values:
            values["balance"] = False
        if values.get("patience") == 0:
            values["patience"] = None
        return replace(self, **values)

    def to_dict(self) -> dict[str, Any]:
        """Plain values by field name."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict`; unknown keys are ignored."""
        return _from_known_keys(cls, data)


CONFIG_PARTS: Final[tuple[type[Any], ...]] = (WindowConfig, ArchitectureConfig, TrainConfig)
"""The three parts of a model's settings, in the order forms and help list them."""


def split_by_part(values: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """Setting values by name -> (window, architecture, training) values; ValueError on an unknown name."""
    parts: tuple[dict[str, Any], dict[str, Any], dict[str, Any]] = ({}, {}, {})
    names = [{item.name for item in fields(part)} | {s.name for s in settings_of(part)} for part in CONFIG_PARTS]
    unknown = sorted(name for name in values if not any(name in known for known in names))
    if unknown:
        raise ValueError(f"Unknown setting(s) {', '.join(unknown)}")
    for name, value in values.items():
        parts[next(index for index, known in enumerate(names) if name in known)][name] = value
    return parts


@dataclass(frozen=True)
class ModelSettings:
    """A whole recipe: window, architecture and training."""

    window: WindowConfig = field(default_factory=WindowConfig)
    architecture: ArchitectureConfig = field(default_factory=ArchitectureConfig)
    training: TrainConfig = field(default_factory=TrainConfig)

    def __post_init__(self) -> None:
        # The one rule across parts: the bins are cut from the quantiles the normalisation fits.
        if self.architecture.input_bins and self.training.normalisation != NORMALISATION_QUANTILE:
            raise ValueError(
                f"input_bins needs the quantile normalisation (--normalisation {NORMALISATION_QUANTILE}), got {self.training.normalisation}"
            )

    def with_values(self, values: dict[str, Any]) -> ModelSettings:
        """These settings with some changed by name (any part; see :func:`split_by_part`)."""
        window, architecture, training = split_by_part(values)
        return ModelSettings(
            self.window.with_values(**window), self.architecture.with_values(**architecture), self.training.with_values(**training)
        )

    def values(self) -> dict[str, Any]:
        """Every user-facing setting's current value by name (what a form shows)."""
        return {s.name: getattr(part, s.name) for part in (self.window, self.architecture, self.training) for s in settings_of(part)}

    def differences(self, other: ModelSettings) -> dict[str, Any]:
        """The settings (by name) where this recipe differs from ``other``."""
        mine, theirs = self.values(), other.values()
        return {name: value for name, value in mine.items() if theirs.get(name) != value}

    def to_dict(self) -> dict[str, Any]:
        """Plain values, one dict per part."""
        return {"window": self.window.to_dict(), "architecture": self.architecture.to_dict(), "training": self.training.to_dict()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ModelSettings:
        """Inverse of :meth:`to_dict`."""
        return cls(
            WindowConfig.from_dict(data["window"]),
            ArchitectureConfig.from_dict(data["architecture"]),
            TrainConfig.from_dict(data["training"]),
        )
