"""What the user gets from the sample, as files to compare before and after a restructure (#30).

``python -m tools.behaviour_snapshot OUT`` writes, for every recording of ``data/sample``, its
labels CSV and per-frame CSV (``export``), and the shipped model's ``metrics.json`` from
``evaluate`` on the sample's test recordings (03, 06), then prints each file's SHA-256. Run it on
two commits and compare the lists: equal hashes are byte-identical outputs. The only fields left
out are the ones that say when and how long (``evaluated_at``-like times and durations), which no
restructure can keep equal.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import shutil
import sys
from pathlib import Path
from typing import Any, Final

from intent_core.cli import main
from intent_core.data import find_recordings
from intent_core.workspace import REPO_ROOT, SAMPLE_DATA_DIR

SHIPPED_MODEL_DIR: Final[Path] = REPO_ROOT / "data" / "models" / "intent-base"
VOLATILE_KEY_PARTS: Final[tuple[str, ...]] = ("_at", "seconds", "_s_", "elapsed", "duration", "time")


def _stable(value: Any) -> Any:
    """``value`` without the keys that record a time or a duration."""
    if isinstance(value, dict):
        return {k: _stable(v) for k, v in value.items() if not any(part in k.lower() for part in VOLATILE_KEY_PARTS)}
    if isinstance(value, list):
        return [_stable(item) for item in value]
    return value


def _run(argv: list[str]) -> None:
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = main(argv)
    if code != 0:
        raise SystemExit(f"{' '.join(argv[:1])} failed with exit code {code}")


def snapshot(out: Path) -> dict[str, str]:
    """Write the outputs under ``out``; each file's SHA-256 by its name."""
    out.mkdir(parents=True, exist_ok=True)
    workspace = out / "workspace"
    for source in find_recordings(SAMPLE_DATA_DIR):
        key = source.key
        _run([
            "export", "--data", str(SAMPLE_DATA_DIR), "--recording", key, "--workspace", str(workspace),
            "--out", str(out / f"{key}_labels.csv"), "--frames-out", str(out / f"{key}_frames.csv"),
        ])  # fmt: skip
    model = out / "model"
    shutil.rmtree(model, ignore_errors=True)
    shutil.copytree(SHIPPED_MODEL_DIR, model)
    (model / "metrics.json").unlink(missing_ok=True)
    _run(
        [
            "evaluate",
            "--model",
            str(model),
            "--data",
            str(SAMPLE_DATA_DIR),
            "--labels",
            "auto",
            "--workspace",
            str(workspace),
            "--test",
            "3,6",
        ]
    )
    metrics = json.loads((model / "metrics.json").read_text())
    (out / "metrics.stable.json").write_text(json.dumps(_stable(metrics), indent=2, sort_keys=True))
    names = sorted(path.name for path in out.iterdir() if path.is_file())
    return {name: hashlib.sha256((out / name).read_bytes()).hexdigest() for name in names}


def main_cli(argv: list[str] | None = None) -> int:
    """Print the SHA-256 of each output, one ``digest  name`` line each."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="folder for the outputs (made if missing)")
    args = parser.parse_args(argv)
    for name, digest in snapshot(args.out).items():
        print(f"{digest}  {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main_cli())
