"""Command line: ``python -m intent_core COMMAND ...``; everything the pages do, without a browser.

Every user-facing failure is an IntentError, printed as one sentence on stderr with exit status 1.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from intent_core.errors import IntentError
from intent_core.sample import DEFAULT_DURATION_S, DEFAULT_SEED, RECORDINGS_PER_LOCATION

ABLATE_DEFAULT_EPOCHS = 50

if TYPE_CHECKING:  # for the annotations only: each command imports what it needs when it runs
    import pandas as pd

    from intent_core.data.adapter import DatasetAdapter
    from intent_core.engine import EngineConfig, Progress
    from intent_core.experiments import DataSpec
    from intent_core.model.training import EpochRecord
    from intent_core.store import LabelStore
    from intent_core.workspace import Workspace

DEBUG_ENV_VAR = "INTENT_DEBUG"


def _parse_ids(text: str) -> list[int]:
    try:
        ids = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated recording ids such as 1,2,4, found {text!r}") from None
    if not ids:
        raise argparse.ArgumentTypeError("expected at least one recording id")
    return ids


def _parse_refs(text: str) -> list[int | str]:
    refs = [_recording_ref(part) for part in text.split(",") if part.strip()]
    if not refs:
        raise argparse.ArgumentTypeError("expected at least one recording id, e.g. 1,2")
    return refs


def _parse_names(text: str) -> list[str]:
    names = [part.strip() for part in text.split(",") if part.strip()]
    if not names:
        raise argparse.ArgumentTypeError("expected comma-separated names, e.g. ana,bo")
    return names


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, found {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, found {text!r}")
    return value


def _number_from(low: float, high: float, expected: str) -> Callable[[str], float]:
    """An argparse type: a number from ``low`` to ``high``, else "expected <expected>, found ..."."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, found {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"expected {expected}, found {text!r}")
        return value

    return parse


_share = _number_from(0.0, 1.0, "a share from 0 to 1")
_heading_margin_deg = _number_from(0.0, 80.0, "degrees from 0 to 80")


def _recording_ref(text: str) -> int | str:
    """A recording id (``7``), or INTERACTION's ``<scenario>/<NNN>`` (NNN written with 3 digits)."""
    text = text.strip()
    if text.isdigit():
        return int(text)
    match = re.match(r"^([^/]+)/(\d{1,3})$", text)
    if match:
        return f"{match.group(1)}/{int(match.group(2)):03d}"
    raise argparse.ArgumentTypeError(f"expected a recording id such as 7, or <scenario>/<NNN> for INTERACTION, found {text!r}")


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
    from intent_core.sample.geometry import locations_by_id

    locations = locations_by_id(args.locations)
    started = time.perf_counter()
    if args.format == "interaction":
        from intent_core.sample.formats import generate_interaction_sample

        keys = generate_interaction_sample(
            args.out, seed=args.seed, duration_s=args.duration_s, locations=locations,
            recordings_per_location=args.recordings_per_location, traffic_scale=args.traffic_scale,
        )  # fmt: skip
        print(f"INTERACTION-format sample ({', '.join(keys)}) written to {args.out} in {time.perf_counter() - started:.1f} s")
        return 0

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
        turn_move_share=args.turn_move_share,
    )
    if args.format != "ind":
        from intent_core.data import get_adapter
        from intent_core.sample.formats import relabel_as_levelx

        relabel_as_levelx(args.out, args.format, get_adapter(args.format).background_scale_down)
    named = "" if args.format == "ind" else f"{args.format} "
    print(f"{named}sample written to {args.out} in {time.perf_counter() - started:.1f} s")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from intent_core.data import adapter_for

    adapter = adapter_for(args.dir, args.dataset)
    sources = adapter.find_recordings(args.dir)
    failures = 0
    for source in sources:
        try:
            recording = adapter.load(source, cache_dir=None if args.no_cache else _workspace(args).cache_dir)
        except IntentError as error:
            failures += 1
            print(f"{source.key}  INVALID  {error}", flush=True)
            continue
        classes = ", ".join(f"{name} {count}" for name, count in recording.class_counts().items()) or "none"
        mapping = "" if source.number is None else f" = recording {source.recording_id}"
        print(
            f"{source.key}{mapping}  location {recording.location_id}{_location_title(adapter, recording.location_id)}  tracks {len(recording.tracks_meta)} ({classes})  "
            f"frames {recording.num_frames}  duration {recording.duration_s:.1f} s",
            flush=True,
        )
        for warning in recording.warnings:
            print(f"{source.key}  WARNING  {warning}", flush=True)
    if failures:
        print(f"{failures} of {len(sources)} recordings in {args.dir} are invalid (read as {adapter.title}).", file=sys.stderr)
        return 1
    print(f"all {len(sources)} recordings in {args.dir} are valid ({adapter.title} format{'' if args.dataset else ', detected'})")
    return 0


def _location_title(adapter: DatasetAdapter, location_id: int) -> str:
    """`` (Bendplatz)`` where the dataset names its locations, else nothing."""
    name = adapter.location_name(location_id)
    return "" if name == f"location {location_id}" else f" ({name})"


def _resolve_roadmap(args: argparse.Namespace, location_id: int, dataset: str | None = None) -> Path:
    from intent_core.services.labels import roadmap_path_for

    return roadmap_path_for(location_id, args.data, _workspace(args), dataset, args.roadmap)


def _engine(args: argparse.Namespace) -> EngineConfig:
    from intent_core.engine import EngineConfig

    try:
        return EngineConfig(args.engine, args.address, args.ship_data)
    except ValueError as error:
        raise IntentError(f"{error}.") from None


def _cmd_label_all(args: argparse.Namespace) -> int:
    from intent_core.labelling.batch import SUMMARY_CSV, label_all, plan_label_tasks
    from intent_core.services.labels import sync_automatic_labels

    engine = _engine(args)
    if args.frames_out is not None:
        raise IntentError("--frames-out writes one recording's frames: use it with --recording, not --all.")
    if args.out.exists() and not args.out.is_dir():
        raise IntentError(f"--out {args.out} is a file: with --all it is the folder that gets one labels CSV per recording.")
    store = _store(args) if args.import_to_store else None
    tasks = plan_label_tasks(args.data, dataset=args.dataset, workspace=args.workspace, roadmap=args.roadmap, ship_data=engine.ship_data)

    def done(row: dict[str, Any], progress: Progress) -> None:
        what = row["error"] or f"{row['tracks']} tracks, {row['kept']} kept"
        print(f"[{progress.describe()}] recording {row['recordingId']:02d}: {what}", flush=True)

    def keep(labels: pd.DataFrame) -> None:
        if store is not None:
            sync_automatic_labels(store, labels)  # on the driver: the store's one writer

    print(f"labelling {len(tasks)} recording(s) of {args.data} on the {engine.name} engine", flush=True)
    summary = label_all(tasks, args.out, engine, on_done=done, on_labels=keep)
    failed = summary[summary["error"] != ""]
    stored = f"; imported into {store.path}" if store is not None else ""
    print(f"wrote {len(summary) - len(failed)} labels CSV(s) and {SUMMARY_CSV} to {args.out}{stored}")
    return _report_failures("recording(s)", [f"{r.recordingId:02d}: {r.error}" for r in failed.itertuples()])


def _report_failures(what: str, failures: list[str]) -> int:
    """Exit status 1 with one line naming every failure, or 0 without any."""
    if not failures:
        return 0
    print(f"error: {len(failures)} {what} failed: " + "; ".join(failures), file=sys.stderr)
    return 1


def _check_output_files(args: argparse.Namespace, what: str) -> None:
    """``--out`` (a ``what`` file) and ``--frames-out``, before any work: not a folder, a name that fits."""
    from intent_core.fileio import check_output_file

    check_output_file(args.out, what)
    if getattr(args, "frames_out", None) is not None:
        check_output_file(args.frames_out, "per-frame CSV")
    if getattr(args, "decisions_out", None) is not None:
        check_output_file(args.decisions_out, "per-decision CSV")


def _cmd_label(args: argparse.Namespace) -> int:
    from intent_core.data import load_recording
    from intent_core.labelling import label_recording, write_frames_csv, write_labels_csv
    from intent_core.roadmap import Roadmap

    if args.all:
        return _cmd_label_all(args)
    if args.engine != "local" or args.address or args.ship_data or args.import_to_store:
        raise IntentError("--engine ray, --address, --ship-data and --import label every recording: use them with --all.")
    _check_output_files(args, "labels CSV")

    started = time.perf_counter()
    recording = load_recording(args.data, args.recording, workspace=args.workspace, dataset=args.dataset)
    roadmap_path = _resolve_roadmap(args, recording.location_id, recording.dataset)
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


def _cmd_roadmap_from_map(args: argparse.Namespace) -> int:
    from intent_core.data import adapter_for
    from intent_core.data.map_roadmap import location_traffic, roadmap_for_location
    from intent_core.maps.from_map import LEFT_OUT_REASONS

    _check_output_files(args, "roadmap JSON")
    if args.out.exists() and not args.force:
        raise IntentError(f"{args.out} exists: pass --force to replace it (a roadmap someone edited would be lost).")
    started = time.perf_counter()
    adapter = adapter_for(args.data, args.dataset)
    traffic = location_traffic(args.data, args.location, dataset=adapter.name, workspace=_workspace(args))
    roadmap, map_path = roadmap_for_location(
        args.data, args.location, dataset=adapter.name, map_file=args.map, heading_margin_deg=args.heading_margin_deg, traffic=traffic
    )
    roadmap.save(args.out)
    facts = roadmap.extra["fromMap"]
    left_out = ", ".join(f"{count} {LEFT_OUT_REASONS[reason]}" for reason, count in facts["leftOut"].items() if count) or "none"
    print(
        f"location {args.location}{_location_title(adapter, args.location)}: {len(roadmap.roads)} regions from {map_path.name} "
        f"({', '.join(roadmap.road_ids)}); placed with {facts['projection']}"
    )
    print(f"junction: {facts['junction']['kind']}, {facts['junction']['rule']}; lanelets left out: {left_out}")
    print(f"wrote {args.out} in {time.perf_counter() - started:.2f} s")
    return 0


def _workspace(args: argparse.Namespace) -> Workspace:
    from intent_core.workspace import Workspace

    return Workspace.resolve(args.workspace)


def _store(args: argparse.Namespace) -> LabelStore:
    """The label store, open for the dataset named (--dataset) or held by --data; without either,
    the store's only dataset (several: one sentence asking which)."""
    from intent_core.data import detect_dataset
    from intent_core.store import LabelStore

    dataset = getattr(args, "dataset", None)
    if dataset is None and getattr(args, "data", None) is not None:
        dataset = detect_dataset(args.data)
    return LabelStore(args.store if args.store is not None else _workspace(args).store_path, dataset)


def _cmd_export(args: argparse.Namespace) -> int:
    from intent_core.services.labels import export_labels

    _check_output_files(args, "labels CSV")
    report = export_labels(
        _store(args), args.data, None if args.all else args.recording, args.out, workspace=_workspace(args), dataset=args.dataset,
        roadmap=args.roadmap, frames_out=args.frames_out, decisions_out=args.decisions_out,
    )  # fmt: skip
    print(
        f"exported {len(report.labels)} tracks of {len(report.recording_ids)} recording(s), {report.decided} with a human decision, to {args.out}"
    )
    if report.decisions is not None:
        print(f"wrote {report.decisions} review-round decision(s) to {args.decisions_out}")
    return 0


def _cmd_round_create(args: argparse.Namespace) -> int:
    from intent_core.data import find_recording
    from intent_core.rounds import ReviewRounds, round_candidates
    from intent_core.services.labels import label_into_store

    store = _store(args)
    ids = [find_recording(args.data, ref, args.dataset).recording_id for ref in args.recordings]
    results = label_into_store(store, args.data, ids, workspace=_workspace(args), dataset=args.dataset, roadmap=args.roadmap)
    rounds = ReviewRounds(store)
    created = rounds.create(
        args.name,
        round_candidates(store, {rid: result.recording.meta.frame_rate_hz for rid, result in results.items()}),
        annotators=args.annotators, double_share=args.double_share, created_by=args.created_by or "command line",
        max_tracks=args.tracks, seed=args.seed, tolerance_s=args.tolerance_s, adjudicator=args.adjudicator,
    )  # fmt: skip
    tracks = rounds.tracks(created.name)
    print(
        f"created round {created.name!r}: {len(tracks)} tracks of {len(ids)} recording(s), {int(tracks['double'].sum())} reviewed twice, "
        f"annotators {', '.join(created.annotators)}{', adjudicator ' + created.adjudicator if created.adjudicator else ''}"
    )
    for person in created.annotators:
        print(f"  {person}: {len(rounds.waiting_for(created.name, person))} track(s) to review")
    return 0


def _cmd_round_list(args: argparse.Namespace) -> int:
    from intent_core.rounds import ReviewRounds

    rounds = ReviewRounds(_store(args))
    names = rounds.names()
    if not names:
        print(f"no review rounds in {rounds.store.path}")
    for name in names:
        report = rounds.agreement(name)
        print(
            f"{name}: {report.tracks} tracks, {report.double_tracks} double ({report.double_decided} decided by both), "
            f"{report.disagreements} disagreement(s), {report.adjudicated} adjudicated, {report.decisions_waiting} decision(s) waiting"
        )
    return 0


def _cmd_agreement(args: argparse.Namespace) -> int:
    import json

    from intent_core.rounds import ReviewRounds

    report = ReviewRounds(_store(args)).agreement(args.round)
    if args.json:
        print(json.dumps(report.as_dict(), indent=2))
        return 0
    print(
        f"round {report.round}: {report.tracks} tracks, {report.double_tracks} reviewed twice ({report.double_decided} by both so far), "
        f"{report.disagreements} disagreement(s), {report.adjudicated} adjudicated, {report.decisions_waiting} decision(s) waiting"
    )
    table = report.summary_table()
    print(table.to_string(index=False, na_rep="–") if not table.empty else "no decisions to compare yet")
    for pair in report.pairs:
        print(f"\nconfusion, {pair.raters[0]} (rows) against {pair.raters[1]} (columns):")
        used = pair.confusion.loc[pair.confusion.sum(axis=1) > 0, pair.confusion.sum(axis=0) > 0]
        print(used.to_string())
    return 0


def _cmd_import(args: argparse.Namespace) -> int:
    from intent_core.services.labels import ImportRequest, import_labels

    store = _store(args)
    request = ImportRequest(args.labels, args.data, args.dataset, overwrite=args.overwrite, dry_run=args.dry_run, annotator=args.annotator)
    report = import_labels(store, request, _workspace(args))
    if args.dry_run:
        for change in report.changes:
            print(
                f"recording {change['recordingId']:02d} track {change['trackId']}: {change['field']} {change['old']!r} -> {change['new']!r}"
            )
    for recording_id, track_id in report.kept_newer:
        print(f"kept recording {recording_id:02d} track {track_id}: its decision in the store is newer than the CSV's")
    print(f"{report.summary()} from {args.labels} into {store.path}" + (" (dry run: nothing written)" if args.dry_run else ""))
    return 0


def _data_spec(args: argparse.Namespace) -> DataSpec:
    from intent_core.experiments import DataSpec

    files, source = _labels_of(args)
    return DataSpec(args.data, list(args.roadmap or []), files, args.workspace, args.dataset, source)


def _labels_of(args: argparse.Namespace) -> tuple[list[Path], str]:
    """``--labels``: the labels CSV files given, and the source of the rest (store or auto)."""
    from intent_core.experiments.runs import LABEL_SOURCES, LABELS_STORE

    given = list(args.labels or [])
    sources = [value for value in given if value in LABEL_SOURCES]
    if sources and len(given) > 1:
        raise IntentError(f"--labels {sources[0]} stands alone: give it once, or give labels CSV files instead (got {' '.join(given)}).")
    return [Path(value) for value in given if value not in LABEL_SOURCES], (sources[0] if sources else LABELS_STORE)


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

    def on_epoch(self, record: EpochRecord, total: int) -> None:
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


def _print_metrics(title: str, metrics: dict[str, Any]) -> None:
    print(
        f"{title}: {metrics['n']} windows, accuracy {metrics['accuracy']:.4f}, macro-F1 {metrics['macro_f1']:.4f}, "
        f"precision {metrics['precision']:.4f}, recall {metrics['recall']:.4f}, loss {metrics['loss']:.4f}"
    )


def _print_baselines(metrics: dict[str, Any]) -> None:
    from intent_core.model.metrics import baselines_of

    for name, baseline in baselines_of(metrics).items():
        print(f"baseline {name}: accuracy {baseline['accuracy']:.4f}, macro-F1 {baseline['macro_f1']:.4f}")


def _given_settings(args: argparse.Namespace) -> dict[str, object]:
    """The model settings the user gave on the command line (argparse default None), by name."""
    from intent_core.model.settings import CONFIG_PARTS, settings_of

    return {s.name: getattr(args, s.name) for part in CONFIG_PARTS for s in settings_of(part) if getattr(args, s.name, None) is not None}


def _cmd_train(args: argparse.Namespace) -> int:
    from intent_core.experiments import train_and_evaluate
    from intent_core.model.network import ModelConfig
    from intent_core.model.presets import get_preset
    from intent_core.threads import configure_torch

    configure_torch()  # every usable core (intent_core.threads)

    try:
        preset = get_preset(args.preset)
    except ValueError as error:
        raise IntentError(str(error)) from None
    try:
        # The preset gives every value; a flag the user gave overrides that one setting.
        given = _given_settings(args)
        if args.device is not None:
            given["device"] = args.device
        settings = preset.settings.with_values(given)
        # Checked here, before any data is read.
        ModelConfig.of(settings.architecture, settings.window.input_names)
    except ValueError as error:
        raise IntentError(f"Invalid training setting: {error}.") from None
    # The preset's recipe, then what the flags changed of it, so the first line is what will run.
    from intent_core.model.settings import CONFIG_PARTS, settings_of

    flags = {setting.name: setting.flag for part in CONFIG_PARTS for setting in settings_of(part)}
    overridden = ", ".join(
        flags.get(name, f"--{name}") if isinstance(value, bool) else f"{flags.get(name, f'--{name}')} {value}"
        for name, value in given.items()
    )
    print(f"preset {preset.name}: {preset.summary}" + (f"; your flags set {overridden}" if overridden else ""), file=sys.stderr)
    progress = _TrainingProgress()
    result = train_and_evaluate(
        _data_spec(args), args.train, args.test, settings, out_dir=args.out, on_epoch=progress.on_epoch,
        on_batch=progress.on_batch, force=args.force, preset=preset.name,
    )  # fmt: skip
    metrics = result.metrics
    _print_metrics("validation", metrics["val"])
    _print_metrics("test", metrics["test"])
    _print_baselines(metrics)
    print(f"labels: {_describe_label_source(result.model.info['data']['label_source'])}")
    print(f"model saved to {args.out} ({result.seconds:.0f} s)")
    return 0


def _describe_label_source(source: object) -> str:
    """A model's label source in words: the store's decision count, the CSV files, or automatic."""
    if isinstance(source, dict):
        checked = source.get("double_checked") or {}
        rounds = ", ".join(
            f"{name} kappa {kappa:.2f}" if kappa is not None else f"{name} kappa undefined"
            for name, kappa in (checked.get("rounds") or {}).items()
        )
        double = f" ({checked['tracks']} of them decided by two annotators: {rounds})" if checked.get("tracks") else ""
        return f"{source['decisions']} reviewed decisions from the label store {source['store']}{double}, automatic labels for the rest"
    if isinstance(source, list):
        return "labels CSV " + ", ".join(str(item["path"]) for item in source)
    return str(source)


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from intent_core.experiments import evaluate_saved
    from intent_core.threads import configure_torch
    from intent_core.workspace import is_shipped_model

    configure_torch()  # every usable core (intent_core.threads)

    started = time.perf_counter()

    def stage(text: str) -> None:
        print(f"[{time.perf_counter() - started:6.1f} s] {text}", file=sys.stderr, flush=True)

    spec = _data_spec(args)
    metrics = evaluate_saved(args.model, spec, args.test, write=not args.no_write, on_stage=stage)
    stage("done")
    if not args.no_write and is_shipped_model(args.model):
        print(f"note: {args.model} is a shipped model (read-only): its metrics.json is left as released; copy the folder to keep these.")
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
    print(f"labels: {_describe_label_source(spec.label_source_record())}")
    return 0


def _sweep_printer(
    name_of: Callable[[dict[str, Any]], str], scores_of: Callable[[dict[str, Any]], str]
) -> Callable[[dict[str, Any], int, int], None]:
    """A sweep's ``on_done``: a line per finished run, with the progress so far and the time left."""
    from intent_core.engine import Progress

    started = time.perf_counter()

    def done(row: dict[str, Any], finished: int, total: int) -> None:
        progress = Progress(finished, total, time.perf_counter() - started)
        result = f"failed: {row['error']}" if row.get("error") else scores_of(row)
        print(f"[{progress.describe()}] {name_of(row)}: {result}", flush=True)

    return done


def _cmd_ablate_locations(args: argparse.Namespace) -> int:
    from intent_core.experiments.locations import DEFAULT_PRESETS, LOCATIONS_CSV, LOCATIONS_MD, run_location_split

    if args.only or args.engine != "local":
        raise IntentError("--split location compares presets (--presets), on this machine: leave out --only and --engine.")
    presets = [name.strip() for name in args.presets.split(",")] if args.presets else list(DEFAULT_PRESETS)
    data = _data_spec(args)
    done = _sweep_printer(
        lambda row: f"location {row['held_out']} held out, {row['preset']} seed {row['seed']}",
        lambda row: (
            f"accuracy {row['lstm_accuracy']:.3f} (trees {row['trees_accuracy']:.3f}, "
            f"kinematic {row['kinematic_accuracy']:.3f}) in {row['seconds']:.0f} s"
        ),
    )

    epochs = args.epochs if args.epochs != ABLATE_DEFAULT_EPOCHS else None
    try:
        results = run_location_split(
            data, [*args.train, *args.test], args.out, presets=presets, seeds=args.seeds, epochs=epochs, jobs=args.jobs,
            force=args.force, on_done=done, as_shipped=args.as_shipped,
        )  # fmt: skip
    except ValueError as error:
        raise IntentError(str(error)) from None
    except KeyboardInterrupt:
        print(f"interrupted: the runs finished so far are in {args.out}/{LOCATIONS_CSV}", file=sys.stderr)
        return 130
    print(f"results written to {args.out}/{LOCATIONS_CSV} and {args.out}/{LOCATIONS_MD}")
    failed = results[results["error"] != ""]
    return _report_failures("run(s)", [f"location {r.held_out} {r.preset} seed {r.seed}: {r.error}" for r in failed.itertuples()])


def _cmd_ablate(args: argparse.Namespace) -> int:
    if args.split == "location":
        return _cmd_ablate_locations(args)
    from intent_core.experiments.ablation import failed_runs, run_ablation
    from intent_core.experiments.specs import AblationJobSpec

    only = [name.strip() for name in args.only.split(",")] if args.only else None
    engine = _engine(args)
    if args.gpus_per_run and not engine.is_ray:
        raise IntentError(f"--gpus-per-run needs --engine ray, got --engine {engine.name}.")
    done = _sweep_printer(
        lambda row: f"{row['variant']} seed {row['seed']}",
        lambda row: f"test accuracy {row['test_accuracy']:.4f}, macro-F1 {row['test_macro_f1']:.4f} ({row['seconds']:.0f} s)",
    )

    label_files, label_source = _labels_of(args)
    spec = AblationJobSpec(
        data_dir=str(args.data), train_ids=tuple(args.train), test_ids=tuple(args.test), out_dir=str(args.out),
        roadmaps=tuple(str(p) for p in args.roadmap or ()), labels_csvs=tuple(str(p) for p in label_files), label_source=label_source,
        workspace=str(args.workspace) if args.workspace else None, dataset=args.dataset, epochs=args.epochs, seeds=args.seeds,
        only=tuple(only) if only else None, patience=args.patience, jobs=args.jobs,
        engine=engine.name, address=engine.address, ship_data=engine.ship_data, gpus_per_run=args.gpus_per_run,
    )  # fmt: skip
    try:
        results = run_ablation(spec, on_done=done, force=args.force)
    except ValueError as error:
        raise IntentError(str(error)) from None
    except KeyboardInterrupt:
        print(f"interrupted: the runs finished so far are in {args.out}/results.csv", file=sys.stderr)
        return 130
    print(f"results written to {args.out}/results.csv and {args.out}/results.md")
    return _report_failures("run(s)", [f"{r.variant} seed {r.seed}: {r.error}" for r in failed_runs(results).itertuples()])


def _cmd_cluster(args: argparse.Namespace) -> int:
    import json

    from intent_core.engine import cluster_summary, ray_session, resolve_address

    with ray_session(args.address) as ray:
        summary = {"address": resolve_address(args.address) or "local", **cluster_summary(ray)}
    if args.json:
        print(json.dumps(summary))
    else:
        print(
            f"Ray at {summary['address']}: {summary['nodes']} node(s), {summary['cpus']:g} CPUs, {summary['gpus']:g} GPUs, "
            f"{summary['memory_gib']:g} GiB memory"
        )
    return 0


def _add_store_arguments(command: argparse.ArgumentParser) -> None:
    command.add_argument("--store", type=Path, default=None, help="label store (default: <workspace>/labels.sqlite)")
    command.add_argument("--workspace", type=Path, default=None, help="workspace folder")


def _add_data_arguments(command: argparse.ArgumentParser, with_train: bool = True) -> None:
    command.add_argument("--data", type=Path, required=True, help="folder of recordings (inD or another registered dataset)")
    _add_dataset_argument(command)
    command.add_argument(
        "--roadmap", type=Path, action="append", help="roadmap JSON; repeat for several locations (default: each location's)"
    )
    command.add_argument(
        "--labels", action="append", metavar="store|auto|CSV",
        help="where the labels come from: 'store' (default: the label store's reviewed decisions first, automatic labels for the "
        "rest), 'auto' (the automatic labels alone), or labels CSV files (repeatable)",
    )  # fmt: skip
    command.add_argument("--workspace", type=Path, default=None, help="workspace folder (default: data/workspace or $INTENT_WORKSPACE)")
    if with_train:
        command.add_argument("--train", type=_parse_ids, required=True, help="training recording ids, e.g. 1,2,4,5")
    command.add_argument("--test", type=_parse_ids, required=True, help="held-out test recording ids, e.g. 3,6")


def _add_engine_arguments(command: argparse.ArgumentParser) -> None:
    from intent_core.engine import CONNECT_TIMEOUT_S, ENGINES, RAY_ADDRESS_ENV_VAR

    command.add_argument(
        "--engine", choices=ENGINES, default="local", help="local: processes on this machine (default); ray: Ray tasks (see --address)"
    )
    command.add_argument(
        "--address", default=None,
        help=f"Ray cluster to join: HOST:PORT, ray://HOST:10001 or auto (default: ${RAY_ADDRESS_ENV_VAR}, else a local Ray instance); "
        f"one that does not answer within {CONNECT_TIMEOUT_S:g} s is an error",
    )  # fmt: skip
    command.add_argument(
        "--ship-data", action="store_true",
        help="with --engine ray: send the recordings through Ray's object store (for nodes without the data folder at the same path)",
    )  # fmt: skip


def _add_dataset_argument(
    command: argparse.ArgumentParser, help_text: str = "the recordings' format (default: detected from the folder)"
) -> None:
    from intent_core.data.registry import dataset_names

    command.add_argument("--dataset", choices=dataset_names(), default=None, help=help_text)


def _literal(text: str) -> str:
    """``text`` as help shown as written: argparse formats help with %, so a per cent sign of
    its own (a share in a preset's summary) must be doubled."""
    return text.replace("%", "%%")


def _add_setting_arguments(command: argparse.ArgumentParser) -> None:
    """One flag per model setting, from the settings' own definitions (name, help, choices, type);
    every default is None so that only what the user gave overrides the preset."""
    from intent_core.model.settings import CONFIG_PARTS, settings_of

    for part in CONFIG_PARTS:
        for setting in settings_of(part):
            if setting.kind is bool:
                # A True default is switched off (--no-balance), a False one on (--bidirectional):
                # the help says what the flag does, then what the setting is.
                switch = "switch off" if setting.default else "switch on"
                command.add_argument(
                    setting.flag, dest=setting.name, action="store_const", const=not setting.default, default=None,
                    help=_literal(f"{switch}: {setting.help}"),
                )  # fmt: skip
                continue
            kind = {
                int: _positive_int if (setting.minimum or 0) >= 1 else int,
                float: _positive_float if (setting.minimum or 0) > 0 else float,
            }
            command.add_argument(
                setting.flag,
                dest=setting.name,
                type=kind.get(setting.kind, str),
                choices=setting.choices,
                default=None,
                help=_literal(setting.help),
            )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command."""
    parser = argparse.ArgumentParser(prog="python -m intent_core", description="INTENT Studio command line.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sample = commands.add_parser("sample", help="generate the deterministic sample recordings (inD format, or --format another)")
    sample.add_argument("--out", type=Path, required=True, help="output folder, e.g. data/sample")
    sample.add_argument("--seed", type=int, default=DEFAULT_SEED, help="random seed (default: the shipped sample's)")
    sample.add_argument("--duration-s", type=_positive_float, default=DEFAULT_DURATION_S, help="length of each recording in seconds")
    sample.add_argument("--traffic-scale", type=_positive_float, default=1.0, help="multiply every arrival rate (busier scenes)")
    sample.add_argument(
        "--recordings-per-location", type=_positive_int, default=RECORDINGS_PER_LOCATION, help="recordings per location (last one held out)"
    )
    sample.add_argument(
        "--locations",
        type=_parse_ids,
        default=None,
        help="comma-separated location ids: the sample's 101,102 (default) and the generated layouts 103 (skewed crossing), "
        "104 (Y-junction), 105 (narrow T-junction) and the roundabouts 106 (4 arms), 107 (3 arms, wide), 108 (5 arms), "
        "109 (mini, 3 arms), 110 (4 arms, skewed)",
    )
    sample.add_argument(
        "--turn-move-share", type=_share, default=1.0,
        help="share of turning drivers who move over within their lane before the turn, 0 to 1 (default 1: every one)",
    )  # fmt: skip
    sample.add_argument(
        "--format", choices=("ind", "round", "unid", "interaction"), default="ind",
        help="the dataset layout to write: inD (the bundled sample), rounD or uniD (inD's layout, their classes), INTERACTION",
    )  # fmt: skip
    sample.set_defaults(handler=_cmd_sample)

    validate = commands.add_parser("validate", help="check every recording in a folder")
    validate.add_argument("dir", type=Path, help="folder of recordings")
    _add_dataset_argument(validate)
    validate.add_argument(
        "--workspace",
        type=Path,
        default=None,
        help="workspace whose cache of validated recordings is used and filled (default: data/workspace or $INTENT_WORKSPACE)",
    )
    validate.add_argument("--no-cache", action="store_true", help="parse and check every file again, ignoring the cache")
    validate.set_defaults(handler=_cmd_validate)

    label = commands.add_parser("label", help="label recordings automatically (RLA, GTL, VFA): one, or --all")
    label.add_argument("--data", type=Path, required=True, help="folder of recordings")
    _add_dataset_argument(label)
    chosen = label.add_mutually_exclusive_group(required=True)
    chosen.add_argument("--recording", type=_recording_ref, help="recording id, e.g. 7 (INTERACTION: also <scenario>/<NNN>)")
    chosen.add_argument("--all", action="store_true", help="every recording of the folder, one task each (see --engine)")
    label.add_argument(
        "--roadmap", type=Path, default=None, help="roadmap JSON (default: the location's, workspace first; with --all, for its location)"
    )
    label.add_argument("--out", type=Path, required=True, help="labels CSV to write (with --all: a folder, one NN_labels.csv each)")
    label.add_argument("--frames-out", type=Path, default=None, help="also write the per-frame CSV (tracks + road, maneuver, ...)")
    label.add_argument("--workspace", type=Path, default=None, help="workspace folder (default: data/workspace or $INTENT_WORKSPACE)")
    label.add_argument(
        "--import", dest="import_to_store", action="store_true",
        help="with --all: also import the labels into the label store (on this machine; human decisions are kept)",
    )  # fmt: skip
    label.add_argument("--store", type=Path, default=None, help="label store for --import (default: <workspace>/labels.sqlite)")
    _add_engine_arguments(label)
    label.set_defaults(handler=_cmd_label)

    from_map = commands.add_parser(
        "roadmap-from-map", help="start a location's roadmap from its lanelet2 map (one region per arm and direction)"
    )
    from_map.add_argument(
        "--data", type=Path, required=True, help="folder of recordings (INTERACTION: the folder with recorded_trackfiles/ and maps/)"
    )
    _add_dataset_argument(from_map)
    from_map.add_argument("--location", type=int, required=True, help="location id (INTERACTION: the scenario's number, 1 = first by name)")
    from_map.add_argument("--out", type=Path, required=True, help="roadmap JSON to write")
    from_map.add_argument("--map", type=Path, default=None, help="the lanelet2 .osm file (default: found under the dataset's maps folder)")
    from_map.add_argument(
        "--heading-margin-deg", type=_heading_margin_deg, default=30.0,
        help="degrees added on each side of the lanes' directions (default: 30)",
    )  # fmt: skip
    from_map.add_argument("--force", action="store_true", help="replace --out if it exists")
    from_map.add_argument(
        "--workspace", type=Path, default=None, help="workspace folder, for the recording's cache (default: data/workspace)"
    )
    from_map.set_defaults(handler=_cmd_roadmap_from_map)

    export = commands.add_parser("export", help="export labels (with every review decision) as a labels CSV")
    export.add_argument("--data", type=Path, required=True, help="folder of recordings")
    _add_dataset_argument(export)
    which = export.add_mutually_exclusive_group(required=True)
    which.add_argument("--recording", type=_recording_ref, help="one recording id (INTERACTION: also <scenario>/<NNN>)")
    which.add_argument("--all", action="store_true", help="every recording in the folder")
    export.add_argument("--out", type=Path, required=True, help="labels CSV to write")
    export.add_argument("--frames-out", type=Path, default=None, help="also the per-frame CSV with the corrected labels (one recording)")
    export.add_argument("--roadmap", type=Path, default=None, help="roadmap JSON (default: the location's)")
    export.add_argument(
        "--decisions-out", type=Path, default=None,
        help="also the per-decision CSV: every review-round decision on these recordings, with annotator, time and round",
    )  # fmt: skip
    _add_store_arguments(export)
    export.set_defaults(handler=_cmd_export)

    review_round = commands.add_parser("round", help="review rounds: a share of the tracks reviewed twice, blind, by two annotators")
    round_commands = review_round.add_subparsers(dest="round_command", required=True, metavar="ROUND_COMMAND")
    create = round_commands.add_parser("create", help="draw a new round's tracks and reviewers")
    create.add_argument("name", help="the round's name")
    create.add_argument("--data", type=Path, required=True, help="folder of recordings")
    _add_dataset_argument(create)
    create.add_argument("--recordings", type=_parse_refs, required=True, help="the round's recordings, e.g. 1,2")
    create.add_argument("--annotators", type=_parse_names, required=True, help="comma-separated annotator names, e.g. ana,bo")
    create.add_argument("--double-share", type=float, default=0.2, help="share of the tracks reviewed twice, 0 to 1 (default 0.2)")
    create.add_argument("--tracks", type=_positive_int, default=None, help="draw this many tracks (default: every reviewable track)")
    create.add_argument("--adjudicator", default="", help="who decides where two disagree (default: anyone but the two)")
    create.add_argument("--tolerance-s", type=float, default=0.5, help="event frames further apart than this are a disagreement")
    create.add_argument("--seed", type=int, default=0, help="seed of the draw (the same seed draws the same tracks)")
    create.add_argument("--created-by", default=None, help="name recorded as the round's creator")
    create.add_argument("--roadmap", type=Path, default=None, help="roadmap JSON (default: the location's)")
    _add_store_arguments(create)
    create.set_defaults(handler=_cmd_round_create)
    listing = round_commands.add_parser("list", help="every round with its progress")
    _add_dataset_argument(listing, "the dataset whose rounds to list (default: the store's only one)")
    _add_store_arguments(listing)
    listing.set_defaults(handler=_cmd_round_list)

    agreement = commands.add_parser("agreement", help="agreement of a review round: Cohen's kappa, confusion, event frames")
    agreement.add_argument("--round", required=True, help="the round's name")
    agreement.add_argument("--json", action="store_true", help="print the whole report as JSON")
    _add_dataset_argument(agreement, "the dataset of the round (default: the store's only one)")
    _add_store_arguments(agreement)
    agreement.set_defaults(handler=_cmd_agreement)

    import_ = commands.add_parser("import", help="load a labels CSV into the label store (the inverse of export)")
    import_.add_argument("--labels", type=Path, required=True, help="labels CSV")
    import_.add_argument("--overwrite", action="store_true", help="replace decisions in the store that are newer than the CSV's")
    import_.add_argument("--dry-run", action="store_true", help="print what would change and write nothing")
    import_.add_argument("--annotator", default=None, help="name for the audit rows (default: each row's annotator)")
    import_.add_argument("--data", type=Path, default=None, help="check the rows against these recordings (tracks, frames)")
    _add_dataset_argument(import_)
    _add_store_arguments(import_)
    import_.set_defaults(handler=_cmd_import)

    from intent_core.model.presets import DEFAULT_PRESET, PRESETS

    train = commands.add_parser("train", help="train an intention model and evaluate it on held-out recordings")
    _add_data_arguments(train)
    train.add_argument("--out", type=Path, required=True, help="model folder to write (new or empty)")
    train.add_argument("--force", action="store_true", help="replace the --out folder if it holds files")
    train.add_argument(
        "--preset", default=DEFAULT_PRESET,
        help="; ".join(_literal(f"{name}: {preset.summary}") for name, preset in PRESETS.items()) + " (default %(default)s); flags override it",
    )  # fmt: skip
    _add_setting_arguments(train)
    train.add_argument("--device", default=None, help="auto (CUDA when present, the default), cpu or cuda")
    train.set_defaults(handler=_cmd_train)

    evaluate = commands.add_parser("evaluate", help="evaluate a saved model on recordings")
    evaluate.add_argument("--model", type=Path, required=True, help="model folder")
    _add_data_arguments(evaluate, with_train=False)
    evaluate.add_argument("--no-write", action="store_true", help="do not update the model's metrics.json (a shipped model's never is)")
    evaluate.set_defaults(handler=_cmd_evaluate)

    ablate = commands.add_parser("ablate", help="run the paper's experiments 1 and 2 on the same data and seeds")
    _add_data_arguments(ablate)
    ablate.add_argument("--out", type=Path, required=True, help="results folder (new or empty)")
    ablate.add_argument("--force", action="store_true", help="write into the --out folder even if it holds files")
    ablate.add_argument(
        "--epochs",
        type=_positive_int,
        default=ABLATE_DEFAULT_EPOCHS,
        help=f"epochs per run (default {ABLATE_DEFAULT_EPOCHS}; with --split location, each preset's own)",
    )
    ablate.add_argument("--seeds", type=_positive_int, default=1, help="seeds per variant (mean and std reported)")
    ablate.add_argument("--only", default=None, help="comma-separated variants, e.g. base,tanh,features_5")
    ablate.add_argument("--jobs", type=_positive_int, default=None, help="parallel processes (default: one per core)")
    ablate.add_argument("--patience", type=_positive_int, default=None, help="early stopping patience")
    _add_engine_arguments(ablate)
    ablate.add_argument(
        "--gpus-per-run",
        type=float,
        default=0.0,
        help="with --engine ray: the share of a GPU each run asks for, e.g. 0.25 (default 0: CPU)",
    )
    ablate.add_argument(
        "--split", choices=("recordings", "location"), default="recordings",
        help="recordings: train on --train, test on --test (default); location: leave one location out, over the recordings of "
        "--train and --test together, each location held out in turn",
    )  # fmt: skip
    ablate.add_argument(
        "--presets", default=None, help="with --split location: comma-separated presets to compare (default: best,transfer)"
    )
    ablate.add_argument(
        "--as-shipped", action="store_true",
        help="with --split location: each run trains the preset's own ensemble (3 networks for best and transfer), not one network",
    )  # fmt: skip
    ablate.set_defaults(handler=_cmd_ablate)

    cluster = commands.add_parser("cluster", help="the Ray cluster's nodes, CPUs, GPUs and memory (what --engine ray would use)")
    cluster.add_argument("--address", default=None, help="Ray cluster: HOST:PORT, ray://HOST:10001 or auto (default: a local instance)")
    cluster.add_argument("--json", action="store_true", help="one JSON line instead of a sentence")
    cluster.set_defaults(handler=_cmd_cluster)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; every user-facing failure is one sentence on stderr and exit status 1."""
    arguments = list(sys.argv[1:] if argv is None else argv)
    if arguments[:1] == ["evaluate"]:
        # Before the parser imports pyarrow (intent_core.memory): what reading the recordings
        # freed goes back before the model runs.
        from intent_core.memory import return_freed_memory

        return_freed_memory()
    parser = build_parser()
    args = parser.parse_args(arguments)
    handler: Callable[[argparse.Namespace], int] = args.handler
    try:
        from intent_core.fileio import check_output_name

        # Every file or folder a command writes is named before it works (#32: a 250-byte model
        # name failed after the whole training).
        for name in ("out", "frames_out", "decisions_out"):
            if getattr(args, name, None) is not None:
                check_output_name(getattr(args, name), f"--{name.replace('_', '-')}")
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
