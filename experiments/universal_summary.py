"""The universal policy's table (journal note 69), from the folders
``experiments/universal_eval.sh`` writes: per task, each policy's mean awareness (the mean over
its seeds, folders ``<label>_seed<k>_<task>``, and each seed's), its specialist's where one is
given, the best baseline (greedy, the formation sweeps, lawnmower) and greedy, and the gap of
the policy's mean to the best baseline and to greedy.

    .venv/bin/python experiments/universal_summary.py <out dir> [<task>=<specialist run> ...]
        [baselines=<dir>]

``baselines=<dir>`` reads the baselines of more tasks from ``<dir>/<baseline>_<task>/`` (e.g.
the Table I rows' test baselines, ``docs/results/runs/student_table1_test/baselines``), beside
``<out dir>/baselines``. Journal note 77's tables:

    runs=docs/results/runs
    .venv/bin/python experiments/universal_summary.py $runs/student_universal/universal_test \
        baselines=$runs/student_table1_test/baselines \
        N2s5R5=$runs/student_table1_test/student_ppo_v1_N2s5R5 ...

A specialist's ``<run>_seed<k>`` folders (e.g. ``row_N2s7R15_seed0``, ``_seed1``) give its
scores on the same start states: ``evaluation.json`` where there is one (the test folders of
``experiments/student_table1.sh``), else ``results.json``, scored at the end of its training.
"""

from __future__ import annotations

import json
import re
import statistics
import sys
from collections import defaultdict
from pathlib import Path

# the contenders, longest names first (formation_local before formation)
BASELINES = ("formation_local", "formation_tree", "formation", "greedy", "lawnmower")


def scores(out: Path, more_baselines: Path | None = None) -> tuple[dict, dict]:
    """``{task: {policy: [Z per seed]}}`` and ``{task: {baseline: Z}}`` (``out/baselines``,
    then ``more_baselines`` for the tasks it has)."""
    policies: dict = defaultdict(lambda: defaultdict(list))
    baselines: dict = defaultdict(dict)
    for file in sorted(out.glob("*/evaluation.json")):  # <label>_seed<k>_<task>
        label, task = re.fullmatch(r"(.*)_seed\d+_(.*)", file.parent.name).groups()
        policies[task][label].append(json.loads(file.read_text())["mean_awareness"])
    files = [*(out / "baselines").glob("*/results.json"),
             *(more_baselines.glob("*/results.json") if more_baselines else [])]
    for file in files:
        found = next(((b, file.parent.name[len(b) + 1:]) for b in BASELINES
                      if file.parent.name.startswith(b + "_")), None)
        if found:  # random, where a folder has it, is no contender
            baselines[found[1]][found[0]] = json.loads(file.read_text())["mean_awareness"]
    return policies, baselines


def specialist(run: str) -> list[float]:
    """Each seed's score: its ``evaluation.json`` (a re-scoring, e.g. on the test start
    states) where the folder has one, else its training's ``results.json``."""
    folders = sorted(Path(run).parent.glob(Path(run).name + "_seed*"))
    files = [next((f / n for n in ("evaluation.json", "results.json") if (f / n).exists()), None)
             for f in folders]
    return [json.loads(file.read_text())["mean_awareness"] for file in files if file]


def table(out: Path, specialists: dict[str, str], more_baselines: Path | None = None) -> str:
    policies, baselines = scores(out, more_baselines)
    lines = ["| task | policy | mean Z (seeds) | specialist (seeds) | best baseline | greedy | "
             "gap to best | gap to greedy |", "|---|---|---|---|---|---|---|---|"]
    for task in sorted(set(baselines) & set(policies), key=lambda t: (t[0] == "M", t)):
        best = max(baselines[task], key=baselines[task].get)
        for label, z in sorted(policies[task].items()):
            mean = statistics.fmean(z)
            spec = specialist(specialists[task]) if task in specialists else []
            spec_text = (f"{statistics.fmean(spec):.4f} ({', '.join(f'{v:.4f}' for v in spec)})"
                         if spec else "–")
            lines.append(
                f"| {task} | {label} | {mean:.4f} ({', '.join(f'{v:.4f}' for v in z)}) | "
                f"{spec_text} | {best} {baselines[task][best]:.4f} | "
                f"{baselines[task].get('greedy', float('nan')):.4f} | "
                f"{mean - baselines[task][best]:+.4f} | "
                f"{mean - baselines[task].get('greedy', float('nan')):+.4f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    given = dict(a.split("=", 1) for a in sys.argv[2:])
    more = given.pop("baselines", None)
    print(table(Path(sys.argv[1]), given, Path(more) if more else None))
