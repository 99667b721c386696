"""The smallest model the CLI trains: one layer of 4 units for one epoch, on the base 5 inputs.

The suite trains it once (the session fixture ``tiny_model_dir`` in conftest.py); a test that
changes a model's folder copies it first."""

from __future__ import annotations

from pathlib import Path
from typing import Final

TINY_MODEL: Final[tuple[str, ...]] = ("--epochs", "1", "--layers", "1", "--units", "4", "--features", "5")
"""The flags that make a model tiny."""


def train_tiny_model(data_dir: Path, out: Path) -> Path:
    """Train the tiny model on recording 07 of ``data_dir``, tested on 08, into ``out``."""
    from intent_core.cli import main

    assert main(["train", "--data", str(data_dir), "--train", "7", "--test", "8", "--out", str(out), *TINY_MODEL]) == 0
    return out
