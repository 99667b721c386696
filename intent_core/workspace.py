"""The workspace folder: everything a user creates (caches, roadmaps, labels, models)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Final

REPO_ROOT: Final[Path] = Path(__file__).resolve().parent.parent
SAMPLE_DATA_DIR: Final[Path] = REPO_ROOT / "data" / "sample"
SHIPPED_MODELS_DIR: Final[Path] = REPO_ROOT / "data" / "models"
DEFAULT_WORKSPACE_DIR: Final[Path] = REPO_ROOT / "data" / "workspace"
WORKSPACE_ENV_VAR: Final[str] = "INTENT_WORKSPACE"


def workspace_dir(override: Path | str | None = None) -> Path:
    """The workspace folder: ``override``, else $INTENT_WORKSPACE, else ``data/workspace``."""
    if override is not None:
        return Path(override)
    env_value = os.environ.get(WORKSPACE_ENV_VAR)
    return Path(env_value) if env_value else DEFAULT_WORKSPACE_DIR


def cache_dir(workspace: Path | str | None = None) -> Path:
    """Folder of parsed-recording caches inside the workspace."""
    return workspace_dir(workspace) / "cache"
