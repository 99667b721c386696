"""Loading speed of a 1M-row tracks.csv: first load (parse + validate + cache) and cached reload.

Run: ``.venv/bin/python -m benchmarks.bench_loading [--rows N]``. Baseline in the same run: plain
``pandas.read_csv`` of the same file. Target: a cached reload well under a second.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import pandas as pd

from benchmarks._tiled import tiled_recording
from intent_core.data import load_recording
from intent_core.workspace import SAMPLE_DATA_DIR


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rows", type=int, default=1_000_000)
    args = parser.parse_args()
    recording = tiled_recording(args.rows)
    with tempfile.TemporaryDirectory() as scratch:
        folder, workspace = Path(scratch) / "data", Path(scratch) / "workspace"
        folder.mkdir()
        shutil.copy(SAMPLE_DATA_DIR / "01_recordingMeta.csv", folder / "01_recordingMeta.csv")
        recording.tracks_meta.to_csv(folder / "01_tracksMeta.csv", index=False)
        recording.tracks.to_csv(folder / "01_tracks.csv", index=False)
        size_mb = (folder / "01_tracks.csv").stat().st_size / 1e6

        started = time.perf_counter()
        pd.read_csv(folder / "01_tracks.csv")
        pandas_s = time.perf_counter() - started

        started = time.perf_counter()
        first = load_recording(folder, 1, workspace=workspace)
        first_s = time.perf_counter() - started

        reloads = []
        for _ in range(5):
            started = time.perf_counter()
            load_recording(folder, 1, workspace=workspace)
            reloads.append(time.perf_counter() - started)
        reload_s = min(reloads)

    print(f"tracks.csv: {len(first.tracks):,} rows, {size_mb:.0f} MB")
    print(f"pandas.read_csv (baseline, no checks): {pandas_s * 1000:7.0f} ms")
    print(f"first load (pyarrow parse + validation + Arrow cache): {first_s * 1000:7.0f} ms  ({pandas_s / first_s:.1f}x the baseline)")
    print(f"cached reload: {reload_s * 1000:7.0f} ms  ({pandas_s / reload_s:.0f}x faster than the baseline; target well under 1000 ms)")


if __name__ == "__main__":
    main()
