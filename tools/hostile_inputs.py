"""A battery of hostile inputs and faults (#32), run the way a user meets them, with a tally.

Each case feeds the command line (in this process, the same ``main``) or the core loader the
pages call something broken, then sorts the outcome: **clean** (refused with one sentence, or,
where taking it is right, taken correctly), or **other** (a traceback, an "unexpected" error, a
wrong result). The cases are new ones, not the tests' own, so the run is a second opinion on them.

    .venv/bin/python -m tools.hostile_inputs [--all]   # a Markdown table, then each "other" (--all: every case)
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import sqlite3
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from intent_core.cli import main
from intent_core.errors import IntentError
from intent_core.store import LabelStore
from intent_core.workspace import SAMPLE_DATA_DIR, SHIPPED_MODELS_DIR


@dataclass(frozen=True)
class Outcome:
    """How one case went: ``clean`` (refused in one sentence, or rightly taken) and what was said."""

    clean: bool
    said: str


def _cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(list(argv))
        except SystemExit as exit_:  # argparse's refusals
            status = int(exit_.code or 0)
    return status, out.getvalue(), err.getvalue()


def refused_by_cli(*argv: str) -> Outcome:
    """Clean when the command fails with one ``error:`` line and no traceback or "unexpected"."""
    status, _out, err = _cli(*argv)
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("[")]
    message = lines[-1] if lines else ""
    clean = status != 0 and "Traceback" not in err and "unexpected" not in err and message.startswith(("error:", "usage:")) is True
    if message.startswith("usage:"):
        clean = status == 2
    return Outcome(clean, message or f"exit {status}, nothing said")


def refused_by(call: Callable[[], object]) -> Outcome:
    """Clean when the core call raises one IntentError sentence (what every page shows)."""
    try:
        call()
    except IntentError as error:
        text = str(error)
        return Outcome("\n" not in text and "Traceback" not in text, text)
    except Exception as error:  # sorting, not handling: any other error is the finding
        return Outcome(False, f"{type(error).__name__}: {error}"[:200])
    return Outcome(False, "taken without a word")


def _model_with(folder: Path, edit: Callable[[dict], None]) -> Path:
    target = folder / f"m{len(list(folder.iterdir()))}"
    shutil.copytree(SHIPPED_MODELS_DIR / "intent-base", target)
    config = json.loads((target / "config.json").read_text())
    edit(config)
    (target / "config.json").write_text(json.dumps(config))
    return target


def _load(path: Path) -> Callable[[], object]:
    from intent_core.model.checkpoint import IntentModel

    return lambda: IntentModel.load(path)


def model_cases(scratch: Path) -> list[tuple[str, Outcome]]:
    """Copies of the shipped model with one config value out of bounds, loaded as every page loads them."""

    def window(**values: object) -> Callable[[dict], None]:
        return lambda c: c["window"].update(values)

    edits: list[tuple[str, Callable[[dict], None]]] = [
        ("window_frames 5e5", window(window_frames=500_000)),
        ("window_frames -3", window(window_frames=-3)),
        ("window_frames 'many'", window(window_frames="many")),
        ("frame_rate_hz 0", window(frame_rate_hz=0)),
        ("frame_rate_hz 2e6", window(frame_rate_hz=2e6)),
        ("horizon_s 1e300", window(horizon_s=1e300)),
        ("horizon_s NaN", window(horizon_s=float("nan"))),
        ("num_classes 10**8", lambda c: c["architecture"].update(num_classes=10**8)),
        ("units 10**7", lambda c: c["architecture"].update(units=10**7)),
        ("layers 500", lambda c: c["architecture"].update(layers=500)),
        ("member members/../..", lambda c: c.update(ensemble_members=["members/../.."])),
        ("member /etc", lambda c: c.update(ensemble_members=["/etc"])),
        ("member members/.", lambda c: c.update(ensemble_members=["members/."])),
        ("config a list", lambda c: (c.clear(), c.update({"x": [1] * 10}))),
        ("config 6 MB", lambda c: c.update(padding="y" * (6 * 2**20))),
    ]
    return [(name, refused_by(_load(_model_with(scratch, edit)))) for name, edit in edits]


def store_cases(scratch: Path) -> list[tuple[str, Outcome]]:
    """``export`` against label store files that are empty, cut, random, damaged, newer or not files."""

    def export_with(store: Path) -> Outcome:
        out = scratch / f"e{time.perf_counter_ns()}.csv"
        return refused_by_cli("export", "--data", str(SAMPLE_DATA_DIR), "--recording", "1", "--out", str(out), "--store", str(store))

    good = scratch / "good.sqlite"
    assert _cli("export", "--data", str(SAMPLE_DATA_DIR), "--recording", "1", "--out", str(scratch / "g.csv"), "--store", str(good))[0] == 0
    with sqlite3.connect(good) as connection:  # the labels table's first page: the one an export reads
        connection.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        labels_page = int(connection.execute("SELECT rootpage FROM sqlite_master WHERE name='labels'").fetchone()[0])
    cases: list[tuple[str, Outcome]] = []
    for name, write in (
        ("zero bytes", lambda p: p.write_bytes(b"")),
        ("half a store", lambda p: p.write_bytes(good.read_bytes()[: good.stat().st_size // 2])),
        ("random bytes", lambda p: p.write_bytes(os.urandom(8192))),
        ("a text file", lambda p: p.write_text("recordingId,trackId\n7,1\n")),
        ("a page zeroed", lambda p: p.write_bytes(_zero_page(good.read_bytes(), labels_page))),
    ):
        path = scratch / f"{name.replace(' ', '_')}.sqlite"
        write(path)
        cases.append((name, export_with(path)))
    newer = scratch / "newer.sqlite"
    shutil.copy(good, newer)
    with sqlite3.connect(newer) as connection:
        connection.execute("PRAGMA user_version = 99")
    cases.append(("a newer version", export_with(newer)))
    folder = scratch / "a_folder.sqlite"
    folder.mkdir()
    cases.append(("a folder", export_with(folder)))
    readonly = scratch / "readonly.sqlite"
    shutil.copy(good, readonly)
    readonly.chmod(0o444)
    if os.geteuid() != 0:  # root writes through file modes
        cases.append(("read-only", export_with(readonly)))
    return cases


def _zero_page(data: bytes, page: int, page_size: int = 4096) -> bytes:
    """``data`` (a SQLite file) with page ``page`` (1-based) all zero bytes."""
    start = (page - 1) * page_size
    return data[:start] + b"\0" * page_size + data[start + page_size :]


def time_cases(scratch: Path) -> list[tuple[str, Outcome]]:
    """An exported CSV re-imported with a decision dated ahead of the clock: refused, and the store unchanged."""
    store, exported = scratch / "t.sqlite", scratch / "t.csv"
    assert _cli("export", "--data", str(SAMPLE_DATA_DIR), "--recording", "1", "--out", str(exported), "--store", str(store))[0] == 0
    labels = pd.read_csv(exported, dtype=str, keep_default_na=False)
    vehicle = labels.index[labels["excluded"] == ""][0]
    cases = []
    for name, stamp in (("2099", "2099-01-01T00:00:00+00:00"), ("a day ahead", None), ("year 9999", "9999-12-31T23:59:59+00:00")):
        if stamp is None:
            stamp = (pd.Timestamp.now(tz="UTC") + pd.Timedelta(days=1)).isoformat()
        edited = labels.copy()
        edited.loc[vehicle, ["status", "annotator", "updatedAt", "maneuver"]] = ["corrected", "eve", stamp, "left"]
        path = scratch / f"t_{name.replace(' ', '_')}.csv"
        edited.to_csv(path, index=False)
        status, out, err = _cli("import", "--labels", str(path), "--store", str(store))
        said = "refused 1 row(s) dated in the future" in out
        kept = LabelStore(store).get(1, int(labels.loc[vehicle, "trackId"])).values["status"] == "auto"
        cases.append((f"updatedAt {name}", Outcome(status == 0 and said and kept and not err, (out or err).strip().splitlines()[-1])))
    return cases


def name_cases(scratch: Path) -> list[tuple[str, Outcome]]:
    """Output names past the file system's limit and paths that are the wrong kind of thing."""
    cases = []
    for length in (243, 256, 4000):
        out = scratch / ("n" * length)
        cases.append(
            (
                f"train --out of {length} characters",
                refused_by_cli("train", "--data", str(SAMPLE_DATA_DIR), "--train", "1", "--test", "3", "--out", str(out), "--epochs", "1"),
            )
        )
    cases.append(
        ("export --out a folder", refused_by_cli("export", "--data", str(SAMPLE_DATA_DIR), "--recording", "1", "--out", str(scratch)))
    )
    cases.append(("--data of 5000 characters", refused_by_cli("validate", "/" + "d" * 5000)))
    cases.append(("--data a file", refused_by_cli("validate", str(SAMPLE_DATA_DIR / "01_tracks.csv"))))
    return cases


def identity_cases(scratch: Path) -> list[tuple[str, Outcome]]:
    """Scenario folders added, renamed, removed and clashing; labels of another recording under a held number."""
    from intent_core.data import find_recordings
    from intent_core.sample.formats import generate_interaction_sample

    folder = scratch / "interaction"
    generate_interaction_sample(folder, duration_s=20.0)
    tracks = folder / "recorded_trackfiles"

    def ids() -> dict[str, int]:
        return {source.key: source.recording_id for source in find_recordings(folder, "interaction")}

    before = ids()
    cases = []
    shutil.copytree(tracks / "DR_SMP_TJunction", tracks / "000_First")
    after = ids()
    cases.append(("a scenario folder added", Outcome(all(after[k] == v for k, v in before.items()), f"{len(after)} recordings")))
    (tracks / "000_First").rename(tracks / "zzz_Last")
    after = ids()
    cases.append(("a scenario folder renamed", Outcome(all(after[k] == v for k, v in before.items()), f"{len(after)} recordings")))
    shutil.rmtree(tracks / "DR_SMP_TJunction")
    after = ids()
    kept = all(after[k] == v for k, v in before.items() if k.startswith("DR_SMP_Crossing"))
    cases.append(("a scenario folder removed", Outcome(kept, f"{len(after)} recordings")))
    shutil.copytree(tracks / "DR_SMP_Crossing", tracks / "DR_X7429")  # the same number as DR_SMP_Crossing
    cases.append(("two scenarios on one number", refused_by_cli("validate", str(folder))))
    shutil.rmtree(tracks / "DR_X7429")
    # inD's recording 01 under rounD's name, into a store that holds inD's 01.
    store, exported = scratch / "i.sqlite", scratch / "i.csv"
    assert _cli("export", "--data", str(SAMPLE_DATA_DIR), "--recording", "1", "--out", str(exported), "--store", str(store))[0] == 0
    other = pd.read_csv(exported, dtype=str, keep_default_na=False).assign(dataset="round")
    other.to_csv(scratch / "round.csv", index=False)
    cases.append(
        ("another dataset's 01 into the store", refused_by_cli("import", "--labels", str(scratch / "round.csv"), "--store", str(store)))
    )
    renamed = other.assign(dataset="ind", recordingName="09")
    renamed.to_csv(scratch / "renamed.csv", index=False)
    cases.append(
        (
            "a CSV naming another recording, --data",
            refused_by_cli(
                "import", "--labels", str(scratch / "renamed.csv"), "--data", str(SAMPLE_DATA_DIR), "--store", str(scratch / "fresh.sqlite")
            ),
        )
    )
    return cases


CATEGORIES: dict[str, Callable[[Path], list[tuple[str, Outcome]]]] = {
    "identity (folders, datasets, CSV names)": identity_cases,
    "future times": time_cases,
    "names and paths": name_cases,
    "label store faults": store_cases,
    "model configs and members": model_cases,
}


def main_(argv: list[str]) -> int:
    """Print the tally as a Markdown table, then each case that was not clean (``--all``: every case)."""
    others = []
    print("| category | tried | clean | other |\n|---|---|---|---|")
    for category, run in CATEGORIES.items():
        with tempfile.TemporaryDirectory() as scratch:
            results = run(Path(scratch))
        clean = sum(outcome.clean for _, outcome in results)
        print(f"| {category} | {len(results)} | {clean} | {len(results) - clean} |", flush=True)
        others += [(category, name, outcome) for name, outcome in results if not outcome.clean or "--all" in argv]
    for category, name, outcome in others:
        print(f"{'clean' if outcome.clean else 'other'}: {category} / {name}: {outcome.said}")
    return 0


if __name__ == "__main__":
    sys.exit(main_(sys.argv[1:]))
