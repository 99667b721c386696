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
        for warning in recording.warnings:
            print(f"{source.key}  WARNING  {warning}", flush=True)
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


def _store(args: argparse.Namespace):
    from intent_core.store import STORE_FILE, LabelStore
    from intent_core.workspace import workspace_dir

    return LabelStore(args.store if args.store is not None else workspace_dir(args.workspace) / STORE_FILE)


def _cmd_export(args: argparse.Namespace) -> int:
    from intent_core.data import find_recordings, load_recording
    from intent_core.labelling import label_recording, write_frames_csv, write_labels_csv
    from intent_core.labelling.pipeline import frames_table
    from intent_core.roadmap import Roadmap

    store = _store(args)
    ids = [source.recording_id for source in find_recordings(args.data)] if args.all else [args.recording]
    if args.frames_out is not None and len(ids) != 1:
        raise IntentError("--frames-out writes one recording's frames: use it with --recording, not --all.")
    results = {}
    for recording_id in ids:
        recording = load_recording(args.data, recording_id, workspace=args.workspace)
        result = label_recording(recording, Roadmap.load(_resolve_roadmap(args, recording.location_id)))
        store.import_auto(result.labels)  # keeps every human decision
        results[recording_id] = result
    labels = store.labels() if args.all else store.labels(args.recording)
    labels = labels[labels["recordingId"].isin(ids)]
    write_labels_csv(labels, args.out)
    if args.frames_out is not None:
        result = results[ids[0]]
        write_frames_csv(frames_table(result.recording, result.roads, labels), args.frames_out)
    decided = int((labels["status"] != "auto").sum())
    print(f"exported {len(labels)} tracks of {len(ids)} recording(s), {decided} with a human decision, to {args.out}")
    return 0


def _cmd_import(args: argparse.Namespace) -> int:
    import pandas as pd

    from intent_core.data import find_recordings, load_recording
    from intent_core.labelling import read_labels_csv
    from intent_core.labelling.labels_csv import check_labels_against_tracks

    store = _store(args)
    labels = read_labels_csv(args.labels)
    if args.data is not None:
        # Against the recordings themselves: every recording named must be there, every track in it.
        available = {source.recording_id for source in find_recordings(args.data)}
        unknown = sorted(set(labels["recordingId"]) - available)
        if unknown:
            line = int(labels.index[labels["recordingId"] == unknown[0]][0]) + 2
            raise IntentError(f"{args.labels.name}, line {line}: recording {unknown[0]:02d} is not in {args.data}.")
        metas = [
            load_recording(args.data, int(r), workspace=args.workspace).tracks_meta.assign(recordingId=int(r))
            for r in labels["recordingId"].unique()
        ]
        known = pd.concat(metas, ignore_index=True)[["recordingId", "trackId", "initialFrame", "finalFrame"]] if metas else None
        source = str(args.data)
    else:
        rows = [(r, t) for r, tracks in store.track_ids().items() for t in tracks]
        known = pd.DataFrame(rows, columns=["recordingId", "trackId"]).assign(initialFrame=pd.NA, finalFrame=pd.NA)
        source = f"the label store {store.path}"
    if known is not None:
        check_labels_against_tracks(labels, args.labels, known, source)
    report = store.import_csv(labels, overwrite=args.overwrite, dry_run=args.dry_run, annotator=args.annotator)
    if args.dry_run:
        for change in report.changes:
            print(
                f"recording {change['recordingId']:02d} track {change['trackId']}: {change['field']} {change['old']!r} -> {change['new']!r}"
            )
    for recording_id, track_id in report.kept_newer:
        print(f"kept recording {recording_id:02d} track {track_id}: its decision in the store is newer than the CSV's")
    print(f"{report.summary()} from {args.labels} into {store.path}" + (" (dry run: nothing written)" if args.dry_run else ""))
    return 0


def _data_spec(args: argparse.Namespace):
    from intent_core.experiments import DataSpec

    return DataSpec(args.data, list(args.roadmap or []), list(args.labels or []), args.workspace)


def _progress_bar(done: int, total: int, width: int = 24) -> str:
    filled = int(round(width * done / max(total, 1)))
    return "#" * filled + "." * (width - filled)


class _TrainingProgress:
    """Epoch lines on stderr, plus a live batch bar when stderr is a terminal."""

    def __init__(self, prefix: str = "") -> None:
        self.prefix = prefix
        self.live = sys.stderr.isatty()
        self.seconds: list[float] = []

    def on_batch(self, epoch: int, batch: int, batches: int) -> None:
        if self.live and (batch % 5 == 0 or batch == batches):
            print(f"\r{self.prefix}epoch {epoch} [{_progress_bar(batch, batches)}] {batch}/{batches}", end="", file=sys.stderr, flush=True)

    def on_epoch(self, record, total: int) -> None:
        val = f" | val loss {record.val_loss:.4f} acc {record.val_accuracy:.4f}" if record.val_loss is not None else ""
        end = "\r" if self.live else ""
        self.seconds.append(record.seconds)
        # Early stopping may end sooner: this is the time left if every epoch runs.
        eta = f", ETA {_duration(sum(self.seconds) / len(self.seconds) * (total - record.epoch))}" if record.epoch < total else ""
        print(
            f"{end}{self.prefix}epoch {record.epoch:>3}/{total} [{_progress_bar(record.epoch, total)}] "
            f"train loss {record.train_loss:.4f} acc {record.train_accuracy:.4f}{val} | {record.seconds:.1f} s{eta}",
            file=sys.stderr,
            flush=True,
        )


def _duration(seconds: float) -> str:
    minutes, rest = divmod(int(round(seconds)), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{rest:02d}s"


def _print_metrics(title: str, metrics: dict) -> None:
    print(
        f"{title}: {metrics['n']} windows, accuracy {metrics['accuracy']:.4f}, macro-F1 {metrics['macro_f1']:.4f}, "
        f"precision {metrics['precision']:.4f}, recall {metrics['recall']:.4f}, loss {metrics['loss']:.4f}"
    )


def _print_baselines(metrics: dict) -> None:
    from intent_core.metrics import baselines_of

    for name, baseline in baselines_of(metrics).items():
        print(f"baseline {name}: accuracy {baseline['accuracy']:.4f}, macro-F1 {baseline['macro_f1']:.4f}")


def _given(args: argparse.Namespace, names: dict[str, str]) -> dict[str, object]:
    """The flags the user gave (argparse default None), keyed by config field name."""
    return {field: getattr(args, flag) for flag, field in names.items() if getattr(args, flag) is not None}


def _cmd_train(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from intent_core.experiments import train_and_evaluate
    from intent_core.model import ModelConfig
    from intent_core.presets import get_preset
    from intent_core.windows import WindowConfig

    try:
        preset = get_preset(args.preset)
    except ValueError as error:
        raise IntentError(str(error)) from None
    try:
        # The preset gives every value; a flag the user gave overrides that one field.
        window = preset.window
        seconds = _given(args, {"window_s": "window_s", "stride_s": "stride_s", "horizon_s": "horizon_s"})
        if seconds:
            timing = {"window_s": window.window_s, "stride_s": window.stride_s, "horizon_s": window.horizon_s, **seconds}
            window = WindowConfig.from_seconds(
                **timing, frame_rate_hz=window.frame_rate_hz, feature_set=window.feature_set, encoding=window.encoding
            )
        window = replace(window, **_given(args, {"features": "feature_set", "encoding": "encoding"}))
        training = replace(
            preset.training,
            **_given(
                args,
                {
                    "epochs": "epochs",
                    "batch_size": "batch_size",
                    "lr": "learning_rate",
                    "seed": "seed",
                    "val_fraction": "val_fraction",
                    "split": "split",
                    "patience": "patience",
                    "device": "device",
                    "monitor": "monitor",
                    "lr_schedule": "lr_schedule",
                    "ensemble": "ensemble",
                },
            ),
        )
        if args.no_balance:
            training = replace(training, balance=False)
        if args.class_weights:
            training = replace(training, class_weights=True, balance=False)
        architecture = {
            **preset.architecture,
            **_given(args, {"layers": "layers", "units": "units", "activation": "activation", "dropout": "dropout", "l2": "l2"}),
        }
        if args.bidirectional:
            architecture["bidirectional_first"] = True
        ModelConfig(input_size=len(window.input_names), **architecture)  # checked here, before any data is read
    except ValueError as error:
        raise IntentError(f"Invalid training setting: {error}.") from None
    print(f"preset {preset.name}: {preset.summary}", file=sys.stderr)
    progress = _TrainingProgress()
    result = train_and_evaluate(
        _data_spec(args),
        args.train,
        args.test,
        window,
        architecture,
        training,
        out_dir=args.out,
        on_epoch=progress.on_epoch,
        on_batch=progress.on_batch,
        force=args.force,
        preset=preset.name,
    )
    metrics = result.metrics
    _print_metrics("validation", metrics["val"])
    _print_metrics("test", metrics["test"])
    _print_baselines(metrics)
    print(f"model saved to {args.out} ({result.seconds:.0f} s)")
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from intent_core.experiments import evaluate_saved

    metrics = evaluate_saved(args.model, _data_spec(args), args.test, write=not args.no_write)
    test = metrics["test"]
    for note in test.get("notes", []):
        print(f"note: {note}")
    _print_metrics("test", test)
    _print_baselines(metrics)
    confusion = test["confusion"]
    print("confusion (rows true, columns predicted; straight, left, right): " + "; ".join(" ".join(map(str, row)) for row in confusion))
    print(
        "earliness: "
        + ", ".join(
            f"{b['from_s']:g}-{b['to_s']:g} s: {b['accuracy']:.3f} (n={b['n']})"
            if b["to_s"] is not None
            else f">{b['from_s']:g} s: {b['accuracy']:.3f} (n={b['n']})"
            for b in test["earliness"]
            if b["n"]
        )
    )
    return 0


def _cmd_ablate(args: argparse.Namespace) -> int:
    from intent_core.ablation import run_ablation

    only = [name.strip() for name in args.only.split(",")] if args.only else None

    def done(row: dict, finished: int, total: int) -> None:
        print(
            f"[{finished}/{total}] {row['variant']} seed {row['seed']}: test accuracy {row['test_accuracy']:.4f}, "
            f"macro-F1 {row['test_macro_f1']:.4f} ({row['seconds']:.0f} s)",
            flush=True,
        )

    try:
        run_ablation(
            args.data,
            args.train,
            args.test,
            args.out,
            roadmaps=args.roadmap or [],
            labels_csvs=args.labels or [],
            workspace=args.workspace,
            epochs=args.epochs,
            seeds=args.seeds,
            only=only,
            jobs=args.jobs,
            patience=args.patience,
            on_done=done,
            force=args.force,
        )
    except ValueError as error:
        raise IntentError(str(error)) from None
    print(f"results written to {args.out}/results.csv and {args.out}/results.md")
    return 0


def _add_store_arguments(command: argparse.ArgumentParser) -> None:
    command.add_argument("--store", type=Path, default=None, help="label store (default: <workspace>/labels.sqlite)")
    command.add_argument("--workspace", type=Path, default=None, help="workspace folder")


def _add_data_arguments(command: argparse.ArgumentParser, with_train: bool = True) -> None:
    command.add_argument("--data", type=Path, required=True, help="folder of inD recordings")
    command.add_argument(
        "--roadmap", type=Path, action="append", help="roadmap JSON; repeat for several locations (default: each location's)"
    )
    command.add_argument("--labels", type=Path, action="append", help="labels CSV to use instead of automatic labels (repeatable)")
    command.add_argument("--workspace", type=Path, default=None, help="workspace folder (default: data/workspace or $INTENT_WORKSPACE)")
    if with_train:
        command.add_argument("--train", type=_parse_ids, required=True, help="training recording ids, e.g. 1,2,4,5")
    command.add_argument("--test", type=_parse_ids, required=True, help="held-out test recording ids, e.g. 3,6")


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

    export = commands.add_parser("export", help="export labels (with every review decision) as a labels CSV")
    export.add_argument("--data", type=Path, required=True, help="folder of inD recordings")
    which = export.add_mutually_exclusive_group(required=True)
    which.add_argument("--recording", type=int, help="one recording id")
    which.add_argument("--all", action="store_true", help="every recording in the folder")
    export.add_argument("--out", type=Path, required=True, help="labels CSV to write")
    export.add_argument("--frames-out", type=Path, default=None, help="also the per-frame CSV with the corrected labels (one recording)")
    export.add_argument("--roadmap", type=Path, default=None, help="roadmap JSON (default: the location's)")
    _add_store_arguments(export)
    export.set_defaults(handler=_cmd_export)

    import_ = commands.add_parser("import", help="load a labels CSV into the label store (the inverse of export)")
    import_.add_argument("--labels", type=Path, required=True, help="labels CSV")
    import_.add_argument("--overwrite", action="store_true", help="replace decisions in the store that are newer than the CSV's")
    import_.add_argument("--dry-run", action="store_true", help="print what would change and write nothing")
    import_.add_argument("--annotator", default=None, help="name for the audit rows (default: each row's annotator)")
    import_.add_argument("--data", type=Path, default=None, help="check the rows against these recordings (tracks, frames)")
    _add_store_arguments(import_)
    import_.set_defaults(handler=_cmd_import)

    # Choices from the core's own definitions (these modules import no torch).
    from intent_core.features import ENCODINGS as ENCODING_NAMES
    from intent_core.features import FEATURE_SETS
    from intent_core.model_settings import ACTIVATIONS, DEFAULT_PRESET_NAME, MONITORS, SCHEDULES, SPLITS

    FEATURE_SET_NAMES = tuple(FEATURE_SETS)

    train = commands.add_parser("train", help="train an intention model and evaluate it on held-out recordings")
    _add_data_arguments(train)
    train.add_argument("--out", type=Path, required=True, help="model folder to write (new or empty)")
    train.add_argument("--force", action="store_true", help="replace the --out folder if it holds files")
    train.add_argument(
        "--preset",
        default=DEFAULT_PRESET_NAME,
        help="paper (default: the paper exactly) or best (this project's recipe); flags override it",
    )
    train.add_argument("--epochs", type=_positive_int, default=None, help="epochs (paper: 50)")
    train.add_argument("--features", choices=FEATURE_SET_NAMES, default=None, help="feature set (paper: 11)")
    train.add_argument(
        "--encoding", choices=ENCODING_NAMES, default=None, help="raw (paper) or relative (heading sin/cos, motion to the last frame)"
    )
    train.add_argument("--window-s", type=_positive_float, default=None, help="window length in seconds (paper: 0.8 = 20 frames at 25 Hz)")
    train.add_argument("--stride-s", type=_positive_float, default=None, help="stride between windows in seconds (paper: 0.48)")
    train.add_argument("--horizon-s", type=float, default=None, help="windows end at least this long before the event (paper: 2.0)")
    train.add_argument("--layers", type=_positive_int, default=None, help="LSTM layers (paper: 3)")
    train.add_argument("--units", type=_positive_int, default=None, help="units per layer (paper: 128)")
    train.add_argument("--activation", choices=ACTIVATIONS, default=None, help="paper: relu")
    train.add_argument("--bidirectional", action="store_true", help="bidirectional first layer")
    train.add_argument("--dropout", type=float, default=None, help="dropout between layers (paper: 0)")
    train.add_argument("--l2", type=float, default=None, help="L2 regularisation factor on the kernels (paper: 0)")
    train.add_argument("--lr", type=float, default=None, help="Adam learning rate (paper: 0.001)")
    train.add_argument("--lr-schedule", choices=SCHEDULES, default=None, help="none (paper) or cosine")
    train.add_argument("--batch-size", type=_positive_int, default=None, help="paper: 32")
    train.add_argument("--split", choices=SPLITS, default=None, help="train/val split: by track (default) or the paper's random windows")
    train.add_argument("--val-fraction", type=float, default=None, help="share of the training tracks for validation (default 0.2)")
    train.add_argument("--seed", type=int, default=None, help="random seed (default 0)")
    train.add_argument(
        "--patience", type=_positive_int, default=None, help="early stopping after N epochs without a better validation score"
    )
    train.add_argument("--monitor", choices=MONITORS, default=None, help="what early stopping follows (default val_loss)")
    train.add_argument(
        "--ensemble", type=_positive_int, default=None, help="train N models (seeds seed..seed+N-1) and average them (paper: 1)"
    )
    train.add_argument("--no-balance", action="store_true", help="keep the majority class whole (no undersampling)")
    train.add_argument("--class-weights", action="store_true", help="weight the loss by inverse class frequency instead of undersampling")
    train.add_argument("--device", default=None, help="auto (CUDA when present, the default), cpu or cuda")
    train.set_defaults(handler=_cmd_train)

    evaluate = commands.add_parser("evaluate", help="evaluate a saved model on recordings")
    evaluate.add_argument("--model", type=Path, required=True, help="model folder")
    _add_data_arguments(evaluate, with_train=False)
    evaluate.add_argument("--no-write", action="store_true", help="do not update the model's metrics.json")
    evaluate.set_defaults(handler=_cmd_evaluate)

    ablate = commands.add_parser("ablate", help="run the paper's experiments 1 and 2 on the same data and seeds")
    _add_data_arguments(ablate)
    ablate.add_argument("--out", type=Path, required=True, help="results folder (new or empty)")
    ablate.add_argument("--force", action="store_true", help="write into the --out folder even if it holds files")
    ablate.add_argument("--epochs", type=_positive_int, default=50)
    ablate.add_argument("--seeds", type=_positive_int, default=1, help="seeds per variant (mean and std reported)")
    ablate.add_argument("--only", default=None, help="comma-separated variants, e.g. base,tanh,features_5")
    ablate.add_argument("--jobs", type=_positive_int, default=None, help="parallel processes (default: one per core)")
    ablate.add_argument("--patience", type=_positive_int, default=None, help="early stopping patience")
    ablate.set_defaults(handler=_cmd_ablate)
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
