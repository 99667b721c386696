"""The pipeline at real scale: time and peak memory per stage for 0.25M, 1M and 4M rows.

Run: ``.venv/bin/python -m benchmarks.bench_scale [--rows 250000,1000000,4000000] [--generator]``.

Every figure comes from a fresh process, because a process's peak memory only grows:

- **cold parse**: ``load_recording`` without the cache (pyarrow parse and every check), against
  the baseline ``pandas.read_csv`` of the same three files; the median of ``--rounds`` fresh
  processes each, run alternately, and their ratio (goal: at most 1.0);
- **label command**: ``python -m intent_core label`` on the recording with an empty workspace, its
  time and peak (goal: at most twice the tracks CSV plus 250 MB);
- **stages**, one process: first load writing the cache, cached reload, label (RLA, GTL, VFA),
  coverage, Roads Apply (an edited roadmap: relabel plus coverage; goal at most 0.5 s at 1M rows
  and 1.5 s at 4M) and the playback scene. Peak memory is the high-water mark after each stage.
- ``--generator``: the sample generator writing one recording of about 0.25M and 1M rows (goal:
  linear, at most 1 GB per 1M rows).
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

LABEL_PEAK_GOAL_EXTRA_MB = 250.0
APPLY_GOAL_S = {1_000_000: 0.5, 4_000_000: 1.5}
GENERATOR_ROWS_PER_S_AT_SCALE_6 = 894.0
"""Rows the generator writes per simulated second at ``--traffic-scale 6`` at location 101 (measured)."""


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def write_recording(rows: int, folder: Path, concurrent: int | None = None) -> None:
    """A tiled recording of about ``rows`` rows as inD files in ``folder`` (made in a process of its
    own, so the measuring ones hold none of it); ``concurrent``: see ``tiled_recording``."""
    import pandas as pd

    from benchmarks._tiled import tiled_recording
    from intent_core.workspace import SAMPLE_DATA_DIR

    folder.mkdir(parents=True)
    recording = tiled_recording(rows, concurrent=concurrent)
    meta = pd.read_csv(SAMPLE_DATA_DIR / "01_recordingMeta.csv")
    meta["duration"] = recording.meta.duration_s
    meta.to_csv(folder / "01_recordingMeta.csv", index=False)
    recording.tracks_meta.to_csv(folder / "01_tracksMeta.csv", index=False)
    recording.tracks.to_csv(folder / "01_tracks.csv", index=False)


def _edited_roadmap():
    """The sample roadmap with its first road's heading range widened by 5 degrees each side: what
    a Roads page Apply sends (a roadmap the labels have not been computed for)."""
    from intent_core.roadmap import Roadmap, roadmap_filename
    from intent_core.workspace import SAMPLE_DATA_DIR

    data = json.loads((SAMPLE_DATA_DIR / roadmap_filename(101)).read_text())
    low, high = data["roads"][0]["heading"]
    data["roads"][0]["heading"] = [low - 5, high + 5]
    return Roadmap.from_dict(data)


def measure_cold_parse(folder: Path) -> dict[str, float]:
    """One cold ``load_recording`` without the cache, in this (fresh) process."""
    from intent_core.data import load_recording

    started = time.perf_counter()
    load_recording(folder, 1, use_cache=False)
    return {"seconds": time.perf_counter() - started, "peak_mb": _peak_mb()}


def measure_pandas(folder: Path) -> dict[str, float]:
    """The baseline: ``pandas.read_csv`` of the recording's three files, in this (fresh) process."""
    import pandas as pd

    started = time.perf_counter()
    for kind in ("recordingMeta", "tracksMeta", "tracks"):
        pd.read_csv(folder / f"01_{kind}.csv")
    return {"seconds": time.perf_counter() - started, "peak_mb": _peak_mb()}


def measure_label_command(folder: Path) -> dict[str, float]:
    """``python -m intent_core label`` with a fresh workspace, run in this (fresh) process."""
    from intent_core.cli import main as cli_main
    from intent_core.roadmap import roadmap_filename
    from intent_core.workspace import SAMPLE_DATA_DIR

    with tempfile.TemporaryDirectory() as scratch:
        started = time.perf_counter()
        arguments = ["label", "--data", str(folder), "--recording", "1", "--roadmap", str(SAMPLE_DATA_DIR / roadmap_filename(101))]
        code = cli_main([*arguments, "--out", str(Path(scratch) / "labels.csv"), "--workspace", str(Path(scratch) / "ws")])
        if code not in (0, None):
            raise SystemExit(f"label exited with {code}")
        return {"seconds": time.perf_counter() - started, "peak_mb": _peak_mb()}


def measure_stages(folder: Path) -> dict[str, object]:
    """The app's stages for the recording in ``folder``, in this process."""
    from intent_core.data import load_recording
    from intent_core.labelling import label_recording
    from intent_core.labelling.coverage import coverage
    from intent_core.playback import PlaybackScene
    from intent_core.roadmap import Roadmap, roadmap_filename
    from intent_core.workspace import SAMPLE_DATA_DIR

    stages: list[tuple[str, float, float]] = []
    with tempfile.TemporaryDirectory() as scratch:
        workspace = Path(scratch) / "workspace"
        roadmap = Roadmap.load(SAMPLE_DATA_DIR / roadmap_filename(101))
        edited = _edited_roadmap()
        start_mb = _peak_mb()

        def stage(name: str, run):
            started = time.perf_counter()
            value = run()
            stages.append((name, time.perf_counter() - started, _peak_mb()))
            return value

        stage("first load, writing the cache", lambda: load_recording(folder, 1, workspace=workspace))
        loaded = stage("cached reload", lambda: load_recording(folder, 1, workspace=workspace))
        result = stage("label (RLA, GTL, VFA)", lambda: label_recording(loaded, roadmap))
        stage("coverage", lambda: coverage(result))
        stage("Roads Apply (relabel + coverage)", lambda: coverage(label_recording(loaded, edited)))
        stage("playback scene", lambda: PlaybackScene(loaded, result.roads.road, result.labels.set_index("trackId")["excluded"]))
    return {"rows": len(loaded.tracks), "start_mb": start_mb, "stages": stages}


def measure_generator(rows: int, folder: Path) -> dict[str, float]:
    """The sample generator writing one recording of about ``rows`` rows, in this (fresh) process."""
    from intent_core.cli import main as cli_main

    duration_s = max(10, round(rows / GENERATOR_ROWS_PER_S_AT_SCALE_6))
    started = time.perf_counter()
    cli_main(
        [
            "sample",
            "--out",
            str(folder),
            "--duration-s",
            str(duration_s),
            "--traffic-scale",
            "6",
            "--recordings-per-location",
            "1",
            "--locations",
            "101",
        ]
    )
    seconds = time.perf_counter() - started
    with next(folder.glob("*_tracks.csv")).open("rb") as handle:
        written = sum(chunk.count(b"\n") for chunk in iter(lambda: handle.read(1 << 24), b"")) - 1
    return {"seconds": seconds, "peak_mb": _peak_mb(), "rows": written}


MODES = {"parse": measure_cold_parse, "pandas": measure_pandas, "label": measure_label_command, "stages": measure_stages}


def _child(mode: str, *arguments: str) -> dict:
    result = subprocess.run([sys.executable, "-m", "benchmarks.bench_scale", "--child", mode, *arguments], capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"bench_scale --child {mode} failed:\n{result.stderr[-2000:]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def report_size(rows: int, rounds: int) -> None:
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch) / "data"
        subprocess.run([sys.executable, "-m", "benchmarks.bench_scale", "--write", str(rows), str(folder)], check=True)
        size_mb = (folder / "01_tracks.csv").stat().st_size / 1e6
        parse, pandas = [], []
        for _ in range(rounds):  # alternately, so a busy moment on the machine hits both alike
            pandas.append(_child("pandas", str(folder)))
            parse.append(_child("parse", str(folder)))
        label = _child("label", str(folder))
        stages = _child("stages", str(folder))

    parse_s = statistics.median(run["seconds"] for run in parse)
    pandas_s = statistics.median(run["seconds"] for run in pandas)
    print(f"\n{stages['rows']:,} rows, tracks.csv {size_mb:.0f} MB")
    print(
        f"  cold parse + validate (median of {rounds})  {parse_s:6.2f} s   peak {max(r['peak_mb'] for r in parse):6.0f} MB"
        f"   = {parse_s / pandas_s:.2f}x pandas.read_csv (goal <= 1.00)"
    )
    print(f"  baseline pandas.read_csv, 3 files   {pandas_s:6.2f} s   peak {max(r['peak_mb'] for r in pandas):6.0f} MB")
    goal_mb = 2 * size_mb + LABEL_PEAK_GOAL_EXTRA_MB
    print(
        f"  `label` command (cold, no cache)    {label['seconds']:6.2f} s   peak {label['peak_mb']:6.0f} MB"
        f"   (goal <= 2 x CSV + {LABEL_PEAK_GOAL_EXTRA_MB:.0f} = {goal_mb:.0f} MB: {'met' if label['peak_mb'] <= goal_mb else 'MISSED'})"
    )
    print(f"  stages in one process (before loading {stages['start_mb']:.0f} MB):")
    for name, seconds, peak_mb in stages["stages"]:
        goal = ""
        if name.startswith("Roads Apply"):
            limit = next((s for r, s in APPLY_GOAL_S.items() if abs(stages["rows"] - r) <= 0.1 * r), None)
            goal = f"   (goal <= {limit} s: {'met' if seconds <= limit else 'MISSED'})" if limit else ""
        print(f"    {name:34s} {seconds:6.2f} s   peak {peak_mb:6.0f} MB{goal}")


def report_generator(sizes: list[int]) -> None:
    print("\nsample generator (--traffic-scale 6, one recording at location 101):")
    runs = []
    for rows in sizes:
        with tempfile.TemporaryDirectory() as scratch:
            runs.append(_child("generator", str(rows), str(Path(scratch) / "out")))
    for figures in runs:
        print(
            f"  {figures['rows']:>9,} rows   {figures['seconds']:6.1f} s ({figures['seconds'] / figures['rows'] * 1e6:.0f} s per 1M rows)"
            f"   peak {figures['peak_mb']:6.0f} MB"
        )
    small, large = runs[0], runs[-1]
    extra_rows = (large["rows"] - small["rows"]) / 1e6
    if extra_rows > 0:
        print(
            f"  from the smaller to the larger: {(large['seconds'] - small['seconds']) / extra_rows:.0f} s and "
            f"{(large['peak_mb'] - small['peak_mb']) / extra_rows:.0f} MB per further 1M rows (linear when the seconds per 1M rows "
            f"agree); goal: at most 1000 MB for 1M rows: {'met' if large['peak_mb'] <= 1000 else 'MISSED'}"
        )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rows", default="250000,1000000,4000000", help="comma-separated row counts")
    parser.add_argument("--rounds", type=int, default=3, help="fresh processes per side for the cold parse ratio")
    parser.add_argument("--generator", action="store_true", help="also time the sample generator at 0.25M and 1M rows")
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    parser.add_argument("--write", nargs="+", metavar="ROWS FOLDER [CONCURRENT]", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        mode, *rest = args.child
        if mode == "generator":
            print(json.dumps(measure_generator(int(rest[0]), Path(rest[1]))))
        else:
            print(json.dumps(MODES[mode](Path(rest[0]))))
        return
    if args.write:
        write_recording(int(args.write[0]), Path(args.write[1]), int(args.write[2]) if len(args.write) > 2 else None)
        return
    import os

    from intent_core.threads import usable_cores

    print(f"{usable_cores()} usable cores, {os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.2f} at the start")
    for rows in (int(r) for r in args.rows.split(",")):
        report_size(rows, args.rounds)
    if args.generator:
        report_generator([250_000, 1_000_000])


if __name__ == "__main__":
    main()
