"""Recordings as a tracker would have measured them, written as a data folder (#28): what a model
trained and tested on measured recordings meets, where the generated ones are exact.

:func:`write_measured` copies a folder of inD recordings with every track's columns measured at
one level of :func:`~intent_core.model.noise.with_measurement_noise` (no track exact). Everything
else (meta, backgrounds, roadmaps, maps, splits) is copied as it is, so the copy labels, trains
and evaluates like any other folder; its labels come from the measured tracks, as a real
recording's do.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from intent_core.data import find_recordings, load_source
from intent_core.model.noise import with_measurement_noise

MEASURED_SEED: int = 11
"""The errors' seed: one folder, one set of errors."""


def write_measured(data_dir: Path, out: Path, level: float) -> list[int]:
    """``data_dir``'s inD recordings written to ``out`` with a tracker's errors at ``level`` for
    every track; returns the recording ids written. ``out`` must not exist yet (written whole:
    a folder under construction is named ``<out>.partial`` and renamed when done)."""
    data_dir, out = Path(data_dir), Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists already: write the measured recordings to a new folder.")
    partial = out.with_name(out.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    shutil.copytree(data_dir, partial, ignore=shutil.ignore_patterns("workspace", "*_tracks.csv"))
    written = []
    for source in find_recordings(data_dir, "ind"):
        recording = load_source(source, use_cache=False)
        tracks_file = f"{source.key}_tracks.csv"
        measured = with_measurement_noise(recording, level, MEASURED_SEED, spread=False)
        measured.tracks[_csv_header(data_dir / tracks_file)].to_csv(partial / tracks_file, index=False)
        written.append(source.recording_id)
    partial.rename(out)
    return written


def _csv_header(path: Path) -> list[str]:
    with path.open(encoding="utf-8") as file:
        return file.readline().strip().split(",")
