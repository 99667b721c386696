"""Mutation testing on a fixed, seeded sample of mutants per module group (docs/mutation.md).

A full ``mutmut run`` of the core is about 11,800 mutants: some 13 hours on 2 cores. This picks
``--per-group`` mutants of each goal group at random (seeded, so a rerun checks the same ones),
runs them through mutmut, and prints the kill score per group as a Markdown table.

    .venv/bin/python -m tools.mutation_sample --per-group 80          # run, then report
    .venv/bin/python -m tools.mutation_sample --per-group 80 --report # report only
    .venv/bin/python -m tools.mutation_sample --survivors             # each survivor's diff

The mutant names come from ``mutmut results --all true`` (run ``mutmut run`` once with no
names, or with this script, to generate them).
"""

from __future__ import annotations

import argparse
import json
import math
import random
import re
import subprocess
import sys
from collections import defaultdict
from pathlib import Path
from typing import Final

MUTMUT: Final[str] = str(Path(sys.executable).with_name("mutmut"))
SAMPLE_SEED: Final[int] = 18

# The goal groups, as module-name prefixes of the mutants (``intent_core.<module>.x_...``).
GOAL_GROUPS: Final[dict[str, tuple[str, ...]]] = {
    "labelling": ("intent_core.labelling.",),
    "roadmap": ("intent_core.roadmap.",),
    "store": ("intent_core.store.",),
    "windows": ("intent_core.model.windows.",),
    "metrics": ("intent_core.model.metrics.",),
    "training": ("intent_core.model.training.",),
    "experiments": (
        "intent_core.experiments.runs.",
        "intent_core.experiments.specs.",
        "intent_core.experiments.variants.",
        "intent_core.experiments.paper_tables.",
    ),
    "ablation": ("intent_core.experiments.ablation.",),
    "data": ("intent_core.data.",),
}
_RESULT_LINE: Final = re.compile(r"^\s*(?P<name>intent_core\.\S+__mutmut_\d+): (?P<status>.+)$")


def mutant_statuses() -> dict[str, str]:
    """Every generated mutant's status as mutmut reports it (killed, survived, not checked, ...)."""
    output = subprocess.run([MUTMUT, "results", "--all", "true"], capture_output=True, text=True, check=True).stdout
    return {m["name"]: m["status"].strip() for m in map(_RESULT_LINE.match, output.splitlines()) if m}


def group_of(name: str) -> str | None:
    """The goal group a mutant belongs to, or None."""
    return next((group for group, prefixes in GOAL_GROUPS.items() if name.startswith(prefixes)), None)


def sample(names: list[str], per_group: int, seed: int = SAMPLE_SEED) -> dict[str, list[str]]:
    """``per_group`` mutants of each goal group (all of a smaller group), the same for the same seed."""
    by_group: dict[str, list[str]] = defaultdict(list)
    for name in sorted(names):
        group = group_of(name)
        if group is not None:
            by_group[group].append(name)
    rng = random.Random(seed)
    return {group: sorted(rng.sample(members, min(per_group, len(members)))) for group, members in sorted(by_group.items())}


def report(chosen: dict[str, list[str]], statuses: dict[str, str]) -> str:
    """The score per group: killed (timeouts count as killed) over the checked sample, with a 95%
    Wilson interval for the whole group's score."""
    lines = ["| group | mutants | sampled | checked | killed | survived | score | 95% interval |", "|---|---|---|---|---|---|---|---|"]
    totals = defaultdict(int)
    for name in statuses:
        group = group_of(name)
        if group:
            totals[group] += 1
    for group, names in chosen.items():
        states = [statuses.get(name, "not checked") for name in names]
        killed = sum(state in {"killed", "timeout"} for state in states)
        checked = sum(state != "not checked" for state in states)
        survived = sum(state == "survived" for state in states)
        score = killed / checked if checked else math.nan
        low, high = _wilson(killed, checked)
        lines.append(
            f"| {group} | {totals[group]} | {len(names)} | {checked} | {killed} | {survived} | {score:.0%} | {low:.0%}–{high:.0%} |"
        )
    return "\n".join(lines)


def _wilson(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    if trials == 0:
        return math.nan, math.nan
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    return centre - half, centre + half


def main() -> int:
    """Run the sample (unless ``--report`` or ``--survivors``) and print the scores or the survivors."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--per-group", type=int, default=80, help="mutants sampled per goal group")
    parser.add_argument("--seed", type=int, default=SAMPLE_SEED)
    parser.add_argument("--report", action="store_true", help="only print the scores of what was run")
    parser.add_argument("--survivors", action="store_true", help="print each sampled survivor's diff")
    parser.add_argument("--max-children", type=int, default=2)
    parser.add_argument("--batch", type=int, default=0, help="run this many unchecked mutants of each group per round (0: all at once)")
    parser.add_argument(
        "--sample-file",
        type=Path,
        default=None,
        help="JSON of the sample per group: written on the first run, read after (code added later leaves it alone)",
    )
    parser.add_argument("--recheck-only", action="store_true", help="with --recheck-survivors: run no further rounds")
    parser.add_argument(
        "--recheck-survivors",
        action="store_true",
        help="first run the sampled survivors (and those no test ran) again, after tests were added to kill them",
    )
    args = parser.parse_args()
    statuses = mutant_statuses()
    if args.sample_file is not None and args.sample_file.is_file():
        # The sample drawn when the scores were first measured: new functions would reshuffle a fresh draw.
        chosen = {group: [n for n in names if n in statuses] for group, names in json.loads(args.sample_file.read_text()).items()}
    else:
        chosen = sample(list(statuses), args.per_group, args.seed)
        if args.sample_file is not None:
            args.sample_file.write_text(json.dumps(chosen, indent=1) + "\n")
    if not args.report and not args.survivors:
        # mutmut runs the names it is given in its own order (module by module): batches of each
        # group in turn make a run stopped early hold some of every group.
        if args.recheck_survivors:
            survivors = [n for names in chosen.values() for n in names if statuses.get(n) in ("survived", "no tests")]
            if survivors:
                print(f"running the {len(survivors)} sampled survivors again", flush=True)
                subprocess.run([MUTMUT, "run", "--max-children", str(args.max_children), *survivors], check=False)
                statuses = mutant_statuses()
                print(report(chosen, statuses), flush=True)
        while not args.recheck_only:
            unchecked = {g: [n for n in names if statuses.get(n) in (None, "not checked")] for g, names in chosen.items()}
            batch = [n for names in unchecked.values() for n in (names[: args.batch] if args.batch else names)]
            if not batch:
                break
            print(f"running {len(batch)} of {sum(map(len, unchecked.values()))} unchecked sampled mutants", flush=True)
            ran = subprocess.run([MUTMUT, "run", "--max-children", str(args.max_children), *batch], check=False)
            statuses = mutant_statuses()
            if ran.returncode != 0:
                print(f"mutmut stopped with exit status {ran.returncode}: see its output above", flush=True)
                break
            print(report(chosen, statuses), flush=True)
    if args.survivors:
        for names in chosen.values():
            for name in names:
                if statuses.get(name) == "survived":
                    print(subprocess.run([MUTMUT, "show", name], capture_output=True, text=True).stdout)
        return 0
    print(report(chosen, statuses))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
