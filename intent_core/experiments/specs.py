"""What a background job runs, as typed specs that round-trip through the job's spec.json."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar, Final

from intent_core.engine import EngineConfig
from intent_core.errors import IntentError
from intent_core.model.settings import ModelSettings

JOB_TRAIN: Final[str] = "train"
JOB_ABLATE: Final[str] = "ablate"
SPLIT_RECORDINGS: Final[str] = "recordings"
SPLIT_LOCATION: Final[str] = "location"
ABLATION_SPLITS: Final[tuple[str, ...]] = (SPLIT_RECORDINGS, SPLIT_LOCATION)


@dataclass(frozen=True)
class DataSource:
    """Where recordings and labels come from (a job's half of :class:`~intent_core.experiments.runs.DataSpec`)."""

    data_dir: str
    train_ids: tuple[int, ...]
    test_ids: tuple[int, ...]
    roadmaps: tuple[str, ...] = ()
    labels_csvs: tuple[str, ...] = ()
    workspace: str | None = None
    dataset: str | None = None
    label_source: str = "store"
    """``store`` (reviewed decisions first) or ``auto``, for recordings no labels CSV covers."""


def _require(data: dict[str, Any], names: tuple[str, ...], what: str) -> None:
    missing = [name for name in names if name not in data]
    if missing:
        raise IntentError(f"The {what} job spec lacks {', '.join(missing)} (it holds {', '.join(sorted(data)) or 'nothing'}).")


def _source_from(data: dict[str, Any]) -> dict[str, Any]:
    return {
        "data_dir": str(data["data_dir"]),
        "train_ids": tuple(int(i) for i in data["train_ids"]),
        "test_ids": tuple(int(i) for i in data["test_ids"]),
        "roadmaps": tuple(str(p) for p in data.get("roadmaps", ())),
        "labels_csvs": tuple(str(p) for p in data.get("labels_csvs", ())),
        "workspace": data.get("workspace"),
        "dataset": data.get("dataset"),
        "label_source": str(data.get("label_source", "store")),
    }


@dataclass(frozen=True)
class TrainJobSpec(DataSource):
    """Train one model into ``out_dir``."""

    kind: ClassVar[str] = JOB_TRAIN
    out_dir: str = ""
    settings: ModelSettings = field(default_factory=ModelSettings)
    preset: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The spec.json form (``kind`` included)."""
        values = {item.name: getattr(self, item.name) for item in fields(self) if item.name != "settings"}
        return {"kind": self.kind, **_plain(values), **self.settings.to_dict()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainJobSpec:
        """Inverse of :meth:`to_dict`; an incomplete spec is one IntentError sentence."""
        _require(data, ("data_dir", "train_ids", "test_ids", "out_dir", "window", "architecture", "training"), "train")
        return cls(**_source_from(data), out_dir=str(data["out_dir"]), settings=ModelSettings.from_dict(data), preset=data.get("preset"))


@dataclass(frozen=True)
class AblationJobSpec(DataSource):
    """Run the ablation's variants x seeds into ``out_dir``."""

    kind: ClassVar[str] = JOB_ABLATE
    out_dir: str = ""
    epochs: int = 50
    seeds: int = 1
    only: tuple[str, ...] | None = None
    patience: int | None = None
    jobs: int | None = None
    engine: str = "local"
    """``local`` (processes on this machine) or ``ray`` (see :mod:`intent_core.engine`)."""
    address: str | None = None
    ship_data: bool = False
    gpus_per_run: float = 0.0
    split: str = SPLIT_RECORDINGS
    """``recordings`` (the variants on train/test) or ``location`` (leave one location out over
    the train and test recordings together, comparing ``presets``)."""
    presets: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        self.engine_config  # noqa: B018 -- validates engine, address and ship_data together
        if self.split not in ABLATION_SPLITS:
            raise ValueError(f"split must be one of {', '.join(ABLATION_SPLITS)}, got {self.split!r}")
        if self.split == SPLIT_LOCATION and self.engine != "local":
            raise ValueError("A leave-one-location-out sweep runs on this machine: choose the local engine.")
        if not 0.0 <= self.gpus_per_run <= 1.0:
            raise ValueError(f"gpus_per_run must be in [0, 1] (a share of one GPU per run), got {self.gpus_per_run}")
        if self.gpus_per_run and self.engine != "ray":
            raise ValueError(f"--gpus-per-run needs --engine ray, got engine {self.engine!r}")

    @property
    def engine_config(self) -> EngineConfig:
        """The engine this sweep runs on."""
        return EngineConfig(self.engine, self.address, self.ship_data)

    def to_dict(self) -> dict[str, Any]:
        """The spec.json form (``kind`` included)."""
        return {"kind": self.kind, **_plain(asdict(self))}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> AblationJobSpec:
        """Inverse of :meth:`to_dict`; an incomplete spec is one IntentError sentence."""
        _require(data, ("data_dir", "train_ids", "test_ids", "out_dir", "epochs"), "ablate")
        only = data.get("only")
        return cls(
            **_source_from(data), out_dir=str(data["out_dir"]), epochs=int(data["epochs"]), seeds=int(data.get("seeds", 1)),
            only=tuple(only) if only else None, patience=data.get("patience"), jobs=data.get("jobs"),
            engine=str(data.get("engine") or "local"), address=data.get("address") or None,
            ship_data=bool(data.get("ship_data", False)), gpus_per_run=float(data.get("gpus_per_run") or 0.0),
            split=str(data.get("split") or SPLIT_RECORDINGS), presets=tuple(data["presets"]) if data.get("presets") else None,
        )  # fmt: skip


JobSpec = TrainJobSpec | AblationJobSpec
JOB_SPECS: Final[dict[str, type[TrainJobSpec] | type[AblationJobSpec]]] = {JOB_TRAIN: TrainJobSpec, JOB_ABLATE: AblationJobSpec}


def _plain(values: dict[str, Any]) -> dict[str, Any]:
    """Tuples as lists and paths as text, as JSON holds them."""
    return {
        key: list(value) if isinstance(value, tuple) else str(value) if isinstance(value, Path) else value for key, value in values.items()
    }


def job_spec_from_dict(data: dict[str, Any]) -> JobSpec:
    """The typed spec of a spec.json (by its ``kind``)."""
    kind = data.get("kind")
    if kind not in JOB_SPECS:
        raise IntentError(f"Unknown job kind {kind!r} (expected one of {', '.join(JOB_SPECS)}).")
    return JOB_SPECS[kind].from_dict(data)
