"""The memory policy of one-shot commands: what pyarrow's CSV reader freed goes back to the system."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from intent_core import cli, memory
from intent_core.workspace import REPO_ROOT

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="pyarrow's jemalloc is in its Linux wheels only")

# Parses a CSV on pyarrow's worker threads, drops the table, and reports anonymous memory (MB)
# before, with the table, and after; the policy is applied first when the argument says so.
_PARSE_AND_DROP = """
import json, sys, time
if sys.argv[1] == "policy":
    from intent_core.memory import return_freed_memory
    applied = return_freed_memory()
else:
    applied = None
import pyarrow as pa, pyarrow.csv as pa_csv
def anon_mb():
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("RssAnon")) / 1024
before = anon_mb()
table = pa_csv.read_csv(sys.argv[2], read_options=pa_csv.ReadOptions(use_threads=True, block_size=1 << 22))
rows, with_table = table.num_rows, anon_mb()
del table
# The kernel's resident count can lag the release by some milliseconds: wait for it, up to 0.5 s.
# No longer: jemalloc's default decay (10 s) hands pages back gradually, and after 2 s it had
# returned four fifths, so a longer wait would pass without the policy's purge setting.
deadline, after = time.monotonic() + 0.5, anon_mb()
while after - before >= (with_table - before) / 2 and time.monotonic() < deadline:
    time.sleep(0.01)
    after = anon_mb()
print(json.dumps({"applied": applied, "backend": pa.default_memory_pool().backend_name, "rows": rows,
                  "before": before, "with_table": with_table, "after": after}))
"""


def _environment_without(*names: str) -> dict[str, str]:
    """This process's environment without ``names``: a child that sees none of the user's choices."""
    return {key: value for key, value in os.environ.items() if key not in names}


def test_pyarrow_returns_freed_memory_at_once_unless_the_user_chose_otherwise() -> None:
    """intent_core sets mimalloc's purge delay to 0 before pyarrow loads (a lower peak when
    loading big recordings), and leaves a value the user set alone."""
    code = "import intent_core, os, pyarrow; print(os.environ['MIMALLOC_PURGE_DELAY'])"
    environment = _environment_without(memory.MIMALLOC_PURGE_ENV_VAR)
    ours = subprocess.run([sys.executable, "-c", code], cwd=REPO_ROOT, env=environment, capture_output=True, text=True, check=True)
    theirs = subprocess.run(
        [sys.executable, "-c", code],
        cwd=REPO_ROOT,
        env={**environment, memory.MIMALLOC_PURGE_ENV_VAR: "25"},
        capture_output=True,
        text=True,
        check=True,
    )
    assert (ours.stdout.strip(), theirs.stdout.strip()) == ("0", "25")


def _clean_env() -> dict[str, str]:
    return _environment_without(memory.ARROW_POOL_ENV_VAR, memory.ARROW_JEMALLOC_CONF_ENV_VAR) | {"PYTHONPATH": str(REPO_ROOT)}


def _parse_and_drop(csv_path: Path, mode: str, env: dict[str, str]) -> dict[str, float | str | int | None]:
    result = subprocess.run(
        [sys.executable, "-c", _PARSE_AND_DROP, mode, str(csv_path)], env=env, capture_output=True, text=True, check=True, timeout=120
    )
    return json.loads(result.stdout)


@pytest.fixture(scope="module")
def csv_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """300,000 rows of 8 random columns: 20 MB, several blocks for the reader's threads."""
    path = tmp_path_factory.mktemp("memory") / "columns.csv"
    values = np.random.default_rng(0).normal(size=(300_000, 8))
    np.savetxt(path, values, delimiter=",", fmt="%.5f", header=",".join(f"c{index}" for index in range(8)), comments="")
    return path


@linux_only
def test_with_the_policy_a_parsed_table_gives_its_memory_back_when_dropped(csv_path: Path) -> None:
    report = _parse_and_drop(csv_path, "policy", _clean_env())
    assert report["applied"] is True and report["backend"] == "jemalloc" and report["rows"] == 300_000
    grown = float(report["with_table"]) - float(report["before"])  # type: ignore[arg-type]
    kept = float(report["after"]) - float(report["before"])  # type: ignore[arg-type]
    assert grown > 15, "the table itself is about 20 MB"
    # With the policy about 0.7 MB stays (0.04 of the growth). About one run in 50 (more often
    # with more reader threads) jemalloc keeps one extent of about 8 MB resident although its pool
    # holds 0 bytes and malloc_trim changes nothing: 8 of 27 MB, 0.32. Without the purge setting
    # (jemalloc's default decay) 1.00 stays after 0.5 s, with mimalloc, pyarrow's default, 0.67.
    assert kept < grown / 2, f"kept {kept:.0f} MB of {grown:.0f} MB"


@linux_only
def test_a_users_own_allocator_stands(csv_path: Path) -> None:
    report = _parse_and_drop(csv_path, "policy", _clean_env() | {memory.ARROW_POOL_ENV_VAR: "system"})
    assert report["applied"] is True and report["backend"] == "system"


@linux_only
def test_once_pyarrow_is_imported_the_policy_changes_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    import pyarrow  # noqa: F401 - the test's own process has it, as any later call would

    monkeypatch.delenv(memory.ARROW_POOL_ENV_VAR, raising=False)
    assert memory.return_freed_memory() is False
    assert memory.ARROW_POOL_ENV_VAR not in os.environ, "no environment change that this process cannot use"


@linux_only
def test_evaluate_applies_the_policy_before_its_parser_and_other_commands_do_not(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    calls: list[str] = []
    monkeypatch.setattr(memory, "return_freed_memory", lambda: calls.append("policy") or True)
    real_parser = cli.build_parser
    monkeypatch.setattr(cli, "build_parser", lambda: calls.append("parser") or real_parser())
    missing = tmp_path / "no-model"
    assert cli.main(["evaluate", "--model", str(missing), "--data", str(tmp_path), "--test", "1"]) == 1
    assert calls == ["policy", "parser"]
    assert "error:" in capsys.readouterr().err
    calls.clear()
    assert cli.main(["validate", str(tmp_path / "no-folder")]) == 1
    assert calls == ["parser"], "training and the rest keep pyarrow's faster default allocator"
