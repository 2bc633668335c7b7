"""Copy finished runs into the repository in a compact form: ``results.json`` and the logged
scalars as one ``scalars.csv`` (a column per tag, a row per iteration, 5 significant digits),
never checkpoints, maps or GIFs, and the ``evaluation.json`` of each ``covrl-evaluate`` of a
run written into a folder of the run (``<run>/on_M6/``) or into a folder of its own beside the
runs (``<src>/<name>/evaluation.json``). ``covrl-report`` reads them all.
The per-step awareness curves (what Fig. 6 plots, most of a results.json) are kept, rounded
to 3 decimals, only with ``--curves``.

    .venv/bin/python experiments/export_runs.py multirun/learning docs/results/runs/learning
    .venv/bin/python experiments/export_runs.py multirun/table1 docs/results/runs/table1 --curves
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path


def compact(result: dict, curves: bool) -> dict:
    if not curves:
        return {k: v for k, v in result.items() if k != "awareness_over_time"}
    rounded = [[round(v, 3) for v in curve] for curve in result.get("awareness_over_time", [])]
    return {**result, "awareness_over_time": rounded}


def scalars(run: Path) -> tuple[list[str], list[list]]:
    """The CSV logger's files ``logs/train/scalars/<group>/<name>.csv`` as one table."""
    columns: dict[str, dict[int, float]] = {}
    for file in sorted((run / "logs").rglob("scalars/**/*.csv")):
        tag = file.relative_to(next(p for p in file.parents if p.name == "scalars"))
        values = columns.setdefault(str(tag.with_suffix("")), {})
        for line in file.read_text().splitlines():
            if line.strip():
                step, value = line.split(",")[:2]
                values[int(float(step))] = float(f"{float(value):.5g}")
    steps = sorted({s for values in columns.values() for s in values})
    tags = sorted(columns)
    return ["frames", *tags], [[s, *(columns[t].get(s, "") for t in tags)] for s in steps]


def export(src: Path, dest: Path, curves: bool = False) -> int:
    count = 0
    # a run of seeds side by side (train.seeds) holds each seed's run in <run>/seed<s>/:
    # exported as <run>_seed<s>, the name its single-seed run would have in the sweep
    runs = [(done, done.parent.name) for done in src.glob("*/results.json")]
    runs += [(done, f"{done.parent.parent.name}_{done.parent.name}")
             for done in src.glob("*/seed*/results.json")]
    for done, name in sorted(runs):
        out = dest / name
        out.mkdir(parents=True, exist_ok=True)
        (out / "results.json").write_text(json.dumps(compact(json.loads(done.read_text()), curves)))
        for again in sorted(done.parent.glob("*/evaluation.json")):  # covrl-evaluate's
            (out / again.parent.name).mkdir(exist_ok=True)
            (out / again.parent.name / "evaluation.json").write_text(
                json.dumps(compact(json.loads(again.read_text()), curves)))
        header, rows = scalars(done.parent)
        if rows:
            with open(out / "scalars.csv", "w", newline="") as f:
                csv.writer(f).writerows([header, *rows])
        count += 1
    for alone in sorted(src.glob("*/evaluation.json")):  # covrl-evaluate output=<src>/<name>
        if not (alone.parent / "results.json").exists():
            (dest / alone.parent.name).mkdir(parents=True, exist_ok=True)
            (dest / alone.parent.name / "evaluation.json").write_text(
                json.dumps(compact(json.loads(alone.read_text()), curves)))
            count += 1
    return count


if __name__ == "__main__":
    src, dest = (Path(a) for a in sys.argv[1:3])
    print(f"exported {export(src, dest, curves='--curves' in sys.argv[3:])} runs to {dest}")
