"""The workspace: every folder a user's work lands in, and the project's own shipped folders.

Nothing else in the project spells these folder names or walks up from ``__file__``: ask a
:class:`Workspace` (``Workspace.resolve()`` is the user's).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Final

REPO_ROOT: Final[Path] = Path(__file__).resolve().parent.parent
SAMPLE_DATA_DIR: Final[Path] = REPO_ROOT / "data" / "sample"
SHIPPED_MODELS_DIR: Final[Path] = REPO_ROOT / "data" / "models"
SHIPPED_RESULTS_DIR: Final[Path] = REPO_ROOT / "docs" / "results"
PAGES_DIR: Final[Path] = REPO_ROOT / "pages"
DEFAULT_WORKSPACE_DIR: Final[Path] = REPO_ROOT / "data" / "workspace"
WORKSPACE_ENV_VAR: Final[str] = "INTENT_WORKSPACE"
MODEL_CONFIG_FILE: Final[str] = "config.json"
"""What marks a folder as a model folder (the checkpoint module's CONFIG_FILE; spelled here so the
workspace can list models without importing torch)."""
MODEL_WEIGHTS_FILE: Final[str] = "weights.safetensors"
"""A model folder's weights (the checkpoint module's WEIGHTS_FILE), spelled here for the same reason:
the pages key their model caches by it before torch is imported."""
ABLATION_RESULTS_FILE: Final[str] = "results.csv"
LOCATION_RESULTS_FILE: Final[str] = "locations.csv"
"""A leave-one-location-out sweep's results (see :mod:`intent_core.experiments.locations`)."""


@dataclass(frozen=True)
class Workspace:
    """One workspace folder and the folders inside it."""

    root: Path

    @classmethod
    def resolve(cls, override: Path | str | None = None) -> Workspace:
        """``override``, else $INTENT_WORKSPACE, else ``data/workspace``."""
        if override is not None:
            return cls(Path(override))
        env_value = os.environ.get(WORKSPACE_ENV_VAR)
        return cls(Path(env_value) if env_value else DEFAULT_WORKSPACE_DIR)

    @property
    def cache_dir(self) -> Path:
        """Parsed-recording caches (Arrow IPC), per dataset."""
        return self.root / "cache"

    @property
    def roadmaps_dir(self) -> Path:
        """Roadmaps saved from the Roads page; they win over a data folder's."""
        return self.root / "roadmaps"

    @property
    def store_path(self) -> Path:
        """The SQLite label store."""
        return self.root / "labels.sqlite"

    @property
    def models_dir(self) -> Path:
        """Models trained from the Models page."""
        return self.root / "models"

    @property
    def jobs_dir(self) -> Path:
        """Background jobs, one folder each (spec, status, log)."""
        return self.root / "jobs"

    @property
    def ablations_dir(self) -> Path:
        """Ablation results started from the Models page."""
        return self.root / "ablations"

    @property
    def exports_dir(self) -> Path:
        """Files prepared for download (the per-frame CSV)."""
        return self.root / "exports"

    def model_dir(self, name: str) -> Path:
        """Where a model trained under ``name`` goes."""
        return self.models_dir / name

    def new_ablation_dir(self, now: datetime | None = None) -> Path:
        """A fresh, time-stamped folder for an ablation's results."""
        return self.ablations_dir / (now or datetime.now()).strftime("%Y%m%d-%H%M%S")

    def model_dirs(self) -> list[Path]:
        """Model folders: the shipped ones (by name), then this workspace's (newest first)."""
        shipped = sorted((p.parent for p in SHIPPED_MODELS_DIR.glob(f"*/{MODEL_CONFIG_FILE}")), key=lambda p: p.name)
        trained = sorted((p.parent for p in self.models_dir.glob(f"*/{MODEL_CONFIG_FILE}")), key=_mtime, reverse=True)
        return shipped + trained

    def ablation_dirs(self) -> list[Path]:
        """Ablation result folders: this workspace's (newest first), then the shipped ones."""

        def folders(root: Path) -> set[Path]:
            return {p.parent for name in (ABLATION_RESULTS_FILE, LOCATION_RESULTS_FILE) for p in root.glob(f"*/{name}")}

        return sorted(folders(self.ablations_dir), reverse=True) + sorted(folders(SHIPPED_RESULTS_DIR))


def is_shipped_model(folder: Path) -> bool:
    """Whether a model folder is one the project ships (not one a user trained)."""
    return Path(folder).resolve().parent == SHIPPED_MODELS_DIR.resolve()


def _mtime(path: Path) -> float:
    return path.stat().st_mtime if path.exists() else 0.0
