"""`evaluate` of the shipped model on the sample's test recordings: seconds and peak memory.

Run: ``.venv/bin/python -m benchmarks.bench_evaluate [--busy 0 1]``. Target (issue 31): at most
20 s and 400 MB. Each case is a fresh ``python -m intent_core evaluate --no-write`` process, timed
from its start, its peak resident memory read from the kernel when it ends. In the same run:

- ``import floor``: a process that imports the CLI's evaluate path and torch, and does nothing;
- ``refit``: the same model folder without its ``baselines.safetensors``, so the baselines are
  fitted again on the model's training recordings (what every evaluate did before the file);
- ``saved``: the shipped folder as it is;
- ``saved, empty workspace``: the same with a workspace that has parsed and labelled nothing yet
  (a fresh clone's first evaluate).

``--busy 1`` runs the cases again beside a process spinning on one core.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.bench_playback_speeds import beside_busy
from intent_core.experiments.runs import default_split
from intent_core.model.fitted_baselines import BASELINES_FILE
from intent_core.workspace import REPO_ROOT, SAMPLE_DATA_DIR, SHIPPED_MODELS_DIR

_PEAK = "import resource, sys; print('peak_kb', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)"


def _run(code: str) -> tuple[float, float]:
    """Seconds and peak MB of ``python -c code`` (its own getrusage, printed as it exits)."""
    started = time.perf_counter()
    result = subprocess.run([sys.executable, "-c", f"{code}\n{_PEAK}"], cwd=REPO_ROOT, capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - started
    if result.returncode != 0:
        raise SystemExit(f"bench_evaluate: the case failed:\n{result.stderr[-2000:]}")
    peak_kb = next(int(line.split()[1]) for line in result.stderr.splitlines() if line.startswith("peak_kb"))
    return seconds, peak_kb / 1024


def _evaluate_code(model_dir: Path, test_ids: list[int], workspace: Path) -> str:
    argv = ["evaluate", "--model", str(model_dir), "--data", str(SAMPLE_DATA_DIR), "--test", ",".join(map(str, test_ids))]
    argv += ["--no-write", "--workspace", str(workspace)]
    return f"from intent_core.cli import main\nmain({argv!r})"


def main() -> None:
    """Print seconds and peak MB of each case, idle and beside busy processes."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=SHIPPED_MODELS_DIR / "intent-base")
    parser.add_argument("--busy", type=int, nargs="*", default=[0, 1], help="busy processes beside, one run each")
    args = parser.parse_args()
    recording_ids = sorted(int(path.name[:2]) for path in SAMPLE_DATA_DIR.glob("*_tracks.csv"))
    _, test_ids = default_split(SAMPLE_DATA_DIR, recording_ids)
    print(f"model {args.model}, test recordings {test_ids}, {os.cpu_count()} cores; target <= 20 s and <= 400 MB")
    with tempfile.TemporaryDirectory() as scratch:
        refit = Path(scratch) / "refit"
        shutil.copytree(args.model, refit)
        workspace = Path(scratch) / "workspace"
        # One untimed run fills the workspace's parse cache, as any earlier look at the recordings has.
        _run(_evaluate_code(args.model, test_ids, workspace))
        cases = {
            "import floor": "import torch, intent_core.cli, intent_core.experiments.runs",
            "refit": _evaluate_code(refit, test_ids, workspace),
            "saved": _evaluate_code(args.model, test_ids, workspace),
        }
        for busy_count in args.busy:
            with beside_busy(busy_count):
                print(f"-- {busy_count} busy process(es) beside")
                for name, code in cases.items():
                    (refit / BASELINES_FILE).unlink(missing_ok=True)  # a refit keeps its fit in a workspace folder
                    seconds, peak_mb = _run(code)
                    print(f"{name:>22}: {seconds:6.1f} s  {peak_mb:6.0f} MB")
                # A fresh clone's first evaluate: nothing parsed or labelled yet, so the recordings'
                # CSV files are read (and libarrow's CSV reader paged in) before the model runs.
                first = Path(tempfile.mkdtemp(dir=scratch, prefix="empty-workspace-"))
                seconds, peak_mb = _run(_evaluate_code(args.model, test_ids, first))
                print(f"{'saved, empty workspace':>22}: {seconds:6.1f} s  {peak_mb:6.0f} MB")


if __name__ == "__main__":
    main()
