"""Command line: ``python -m intent_core COMMAND ...``; everything the pages do, without a browser.

Every user-facing failure is an IntentError, printed as one sentence on stderr with exit status 1.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from intent_core.errors import IntentError
from intent_core.sample import DEFAULT_DURATION_S, DEFAULT_SEED, RECORDINGS_PER_LOCATION

DEBUG_ENV_VAR = "INTENT_DEBUG"


def _parse_ids(text: str) -> list[int]:
    try:
        ids = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated recording ids such as 1,2,4, found {text!r}") from None
    if not ids:
        raise argparse.ArgumentTypeError("expected at least one recording id")
    return ids


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, found {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, found {text!r}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, found {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, found {text!r}")
    return value


def _cmd_sample(args: argparse.Namespace) -> int:
    from intent_core.sample import generate_sample
    from intent_core.sample.geometry import SAMPLE_LOCATIONS

    locations = SAMPLE_LOCATIONS
    if args.locations:
        wanted = set(args.locations)
        locations = tuple(loc for loc in SAMPLE_LOCATIONS if loc.location_id in wanted)
        unknown = wanted - {loc.location_id for loc in locations}
        if unknown:
            known = ", ".join(str(loc.location_id) for loc in SAMPLE_LOCATIONS)
            raise IntentError(f"Unknown sample location {', '.join(map(str, sorted(unknown)))} (known: {known}).")
    started = time.perf_counter()

    def report(key: str, location: object, recording: object) -> None:
        tracks = recording.tracks  # type: ignore[attr-defined]
        print(f"wrote {key} ({location.name}): {tracks['trackId'].nunique()} tracks, {len(tracks)} rows", flush=True)  # type: ignore[attr-defined]

    generate_sample(
        args.out,
        seed=args.seed,
        duration_s=args.duration_s,
        traffic_scale=args.traffic_scale,
        locations=locations,
        recordings_per_location=args.recordings_per_location,
        progress=report,
    )
    print(f"sample written to {args.out} in {time.perf_counter() - started:.1f} s")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from intent_core.data import find_recordings, get_adapter

    sources = find_recordings(args.dir)
    adapter = get_adapter()
    failures = 0
    for source in sources:
        try:
            recording = adapter.load(source, cache_dir=None)
        except IntentError as error:
            failures += 1
            print(f"{source.key}  INVALID  {error}", flush=True)
            continue
        classes = ", ".join(f"{name} {count}" for name, count in recording.class_counts().items()) or "none"
        print(
            f"{source.key}  location {recording.location_id}  tracks {len(recording.tracks_meta)} ({classes})  "
            f"frames {recording.num_frames}  duration {recording.duration_s:.1f} s",
            flush=True,
        )
    if failures:
        print(f"{failures} of {len(sources)} recordings in {args.dir} are invalid.", file=sys.stderr)
        return 1
    print(f"all {len(sources)} recordings in {args.dir} are valid")
    return 0


def _resolve_roadmap(args: argparse.Namespace, location_id: int) -> Path:
    from intent_core.roadmap import find_roadmap_path, roadmap_filename
    from intent_core.workspace import workspace_dir

    if args.roadmap is not None:
        return args.roadmap
    found = find_roadmap_path(location_id, args.data, workspace_dir(args.workspace))
    if found is None:
        raise IntentError(
            f"No roadmap for location {location_id}: pass --roadmap FILE or put {roadmap_filename(location_id)} in {args.data} "
            "(the Roads page draws one)."
        )
    return found


def _cmd_label(args: argparse.Namespace) -> int:
    from intent_core.data import load_recording
    from intent_core.labelling import label_recording, write_frames_csv, write_labels_csv
    from intent_core.roadmap import Roadmap

    started = time.perf_counter()
    recording = load_recording(args.data, args.recording, workspace=args.workspace)
    roadmap_path = _resolve_roadmap(args, recording.location_id)
    result = label_recording(recording, Roadmap.load(roadmap_path))
    write_labels_csv(result.labels, args.out)
    if args.frames_out is not None:
        write_frames_csv(result.frames, args.frames_out)
    counts = result.summary()
    maneuvers = ", ".join(f"{name.split('.', 1)[1]} {n}" for name, n in counts.items() if name.startswith("maneuver."))
    excluded = ", ".join(f"{name.split('.', 1)[1]} {n}" for name, n in counts.items() if name.startswith("excluded.")) or "none"
    print(
        f"recording {recording.recording_id:02d} (location {recording.location_id}, roadmap {roadmap_path.name}): "
        f"{counts['tracks']} tracks; {counts['kept']} kept ({maneuvers or 'none'}); excluded: {excluded}"
    )
    written = f"{args.out}" + (f" and {args.frames_out}" if args.frames_out is not None else "")
    print(f"wrote {written} in {time.perf_counter() - started:.2f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m intent_core", description="INTENT Studio command line.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sample = commands.add_parser("sample", help="generate the deterministic inD-format sample recordings")
    sample.add_argument("--out", type=Path, required=True, help="output folder, e.g. data/sample")
    sample.add_argument("--seed", type=int, default=DEFAULT_SEED, help="random seed (default: the shipped sample's)")
    sample.add_argument("--duration-s", type=_positive_float, default=DEFAULT_DURATION_S, help="length of each recording in seconds")
    sample.add_argument("--traffic-scale", type=_positive_float, default=1.0, help="multiply every arrival rate (busier scenes)")
    sample.add_argument(
        "--recordings-per-location", type=_positive_int, default=RECORDINGS_PER_LOCATION, help="recordings per location (last one held out)"
    )
    sample.add_argument("--locations", type=_parse_ids, default=None, help="comma-separated sample location ids (101,102)")
    sample.set_defaults(handler=_cmd_sample)

    validate = commands.add_parser("validate", help="check every recording in a folder")
    validate.add_argument("dir", type=Path, help="folder of inD recordings")
    validate.set_defaults(handler=_cmd_validate)

    label = commands.add_parser("label", help="label one recording automatically (RLA, GTL, VFA)")
    label.add_argument("--data", type=Path, required=True, help="folder of inD recordings")
    label.add_argument("--recording", type=int, required=True, help="recording id, e.g. 7")
    label.add_argument("--roadmap", type=Path, default=None, help="roadmap JSON (default: the location's, workspace first)")
    label.add_argument("--out", type=Path, required=True, help="labels CSV to write (one row per track)")
    label.add_argument("--frames-out", type=Path, default=None, help="also write the per-frame CSV (tracks + road, maneuver, ...)")
    label.add_argument("--workspace", type=Path, default=None, help="workspace folder (default: data/workspace or $INTENT_WORKSPACE)")
    label.set_defaults(handler=_cmd_label)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler: Callable[[argparse.Namespace], int] = args.handler
    try:
        return handler(args)
    except IntentError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as error:
        if os.environ.get(DEBUG_ENV_VAR):
            raise
        print(
            f"error: unexpected {type(error).__name__}: {error} (set {DEBUG_ENV_VAR}=1 to see the traceback)",
            file=sys.stderr,
        )
        return 1
