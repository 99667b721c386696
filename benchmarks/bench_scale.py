"""The pipeline at real scale: time and peak memory per stage for 0.25M, 1M and 4M rows.

Run: ``.venv/bin/python -m benchmarks.bench_scale [--rows 250000,1000000,4000000]``. Each size
runs in a fresh process (peak memory is the process's high-water mark after each stage, so it
only grows). Stages: parse (load without the cache: pyarrow parse and every check), cached
reload, label (RLA, GTL, VFA), coverage, playback scene. The baseline beside them, in the same
process: ``pandas.read_csv`` of the same tracks file, and the file's size.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def write_recording(rows: int, folder: Path) -> None:
    """A tiled recording of about ``rows`` rows as inD files in ``folder`` (made in the parent, so
    the measuring process holds none of it)."""
    from benchmarks._tiled import tiled_recording
    from intent_core.workspace import SAMPLE_DATA_DIR

    folder.mkdir(parents=True)
    recording = tiled_recording(rows)
    shutil.copy(SAMPLE_DATA_DIR / "01_recordingMeta.csv", folder / "01_recordingMeta.csv")
    recording.tracks_meta.to_csv(folder / "01_tracksMeta.csv", index=False)
    recording.tracks.to_csv(folder / "01_tracks.csv", index=False)


def measure(folder: Path) -> dict[str, object]:
    """All stages for the recording in ``folder``, in this process."""
    import pandas as pd

    from intent_core.data import load_recording
    from intent_core.labelling import label_recording
    from intent_core.labelling.coverage import coverage
    from intent_core.playback import PlaybackScene
    from intent_core.roadmap import Roadmap, roadmap_filename
    from intent_core.workspace import SAMPLE_DATA_DIR

    stages: list[tuple[str, float, float]] = []
    with tempfile.TemporaryDirectory() as scratch:
        workspace = Path(scratch) / "workspace"
        size_mb = (folder / "01_tracks.csv").stat().st_size / 1e6
        roadmap = Roadmap.load(SAMPLE_DATA_DIR / roadmap_filename(101))
        start_mb = _peak_mb()

        def stage(name: str, run):
            started = time.perf_counter()
            value = run()
            stages.append((name, time.perf_counter() - started, _peak_mb()))
            return value

        stage("parse + validate (no cache)", lambda: load_recording(folder, 1, use_cache=False))
        stage("first load, writing the cache", lambda: load_recording(folder, 1, workspace=workspace))
        loaded = stage("cached reload", lambda: load_recording(folder, 1, workspace=workspace))
        result = stage("label (RLA, GTL, VFA)", lambda: label_recording(loaded, roadmap))
        stage("coverage", lambda: coverage(result))
        stage("playback scene", lambda: PlaybackScene(loaded, result.roads.road, result.labels.set_index("trackId")["excluded"]))
        started = time.perf_counter()
        pd.read_csv(folder / "01_tracks.csv")
        pandas_s = time.perf_counter() - started
    return {"rows": len(loaded.tracks), "size_mb": size_mb, "start_mb": start_mb, "stages": stages, "pandas_s": pandas_s}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rows", default="250000,1000000,4000000", help="comma-separated row counts")
    parser.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--write", nargs=2, metavar=("ROWS", "FOLDER"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure(args.child)))
        return
    if args.write:
        write_recording(int(args.write[0]), Path(args.write[1]))
        return
    from intent_core.threads import usable_cores

    print(f"{usable_cores()} usable cores; peak memory is the process's high-water mark after each stage")
    for rows in (int(r) for r in args.rows.split(",")):
        with tempfile.TemporaryDirectory() as scratch:
            folder = Path(scratch) / "data"
            # Linux keeps a process's peak memory across exec: the recording is written by a
            # process of its own, so the measuring one starts from a small parent.
            command = [sys.executable, "-m", "benchmarks.bench_scale"]
            subprocess.run([*command, "--write", str(rows), str(folder)], check=True)
            result = subprocess.run(
                [sys.executable, "-m", "benchmarks.bench_scale", "--child", str(folder)], capture_output=True, text=True, check=True
            )
        figures = json.loads(result.stdout.strip().splitlines()[-1])
        print(
            f"\n{figures['rows']:,} rows, tracks.csv {figures['size_mb']:.0f} MB; pandas.read_csv (baseline) "
            f"{figures['pandas_s']:.2f} s; before loading {figures['start_mb']:.0f} MB"
        )
        for name, seconds, peak_mb in figures["stages"]:
            ratio = f"  ({seconds / figures['pandas_s']:.2f}x pandas.read_csv)" if name.startswith("parse") else ""
            print(f"  {name:32s} {seconds:7.2f} s   peak {peak_mb:6.0f} MB{ratio}")


if __name__ == "__main__":
    main()
