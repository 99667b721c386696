"""Recordings written as a tracker would have measured them (#28): the same folder, the same rows
and columns, every track's measured columns off by the level's errors, and nothing else."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from intent_core.data import load_recording
from intent_core.experiments.measured import write_measured


def test_a_measured_copy_keeps_the_folder_and_moves_only_the_measured_columns(small_dataset_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "measured"
    written = write_measured(small_dataset_dir, out, 1.0)
    originals = sorted(path.name for path in small_dataset_dir.iterdir() if path.name != "workspace")
    assert sorted(path.name for path in out.iterdir()) == originals
    assert written == sorted(int(name[:2]) for name in originals if name.endswith("_tracks.csv"))
    for recording_id in written:
        exact = pd.read_csv(small_dataset_dir / f"{recording_id:02d}_tracks.csv")
        measured = pd.read_csv(out / f"{recording_id:02d}_tracks.csv")
        assert list(measured.columns) == list(exact.columns) and len(measured) == len(exact)
        for name in ("recordingId", "trackId", "frame", "width", "length"):
            assert measured[name].equals(exact[name]), name
        # Every track at level 1: the position's wander and white noise, sqrt(0.10^2 + 0.02^2) m an axis.
        assert np.std(measured["yCenter"] - exact["yCenter"]) == pytest.approx(math.hypot(0.10, 0.02), rel=0.2)
        assert (measured["latVelocity"] - exact["latVelocity"]).abs().mean() > 0.02
        # The copy reads as a recording like any other.
        assert len(load_recording(out, recording_id, use_cache=False).tracks) == len(exact)
    with pytest.raises(FileExistsError, match="exists already"):
        write_measured(small_dataset_dir, out, 1.0)
