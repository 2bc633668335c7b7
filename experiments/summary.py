"""The tables of docs/training.md's learning section, from committed run folders: one row per
variant (the run name without its ``_seed<k>`` suffix), with the mean over seeds of the Table I
mean awareness and xi, and each seed's value.

    .venv/bin/python experiments/summary.py docs/results/runs/learning [more folders]
"""

from __future__ import annotations

import json
import re
import statistics
import sys
from collections import defaultdict
from pathlib import Path


def rows(folders: list[Path]) -> dict[str, list[dict]]:
    variants: dict[str, list[dict]] = defaultdict(list)
    for folder in folders:
        for file in sorted(folder.glob("*/results.json")):
            name = re.sub(r"_seed\d+$", "", file.parent.name)
            variants[name].append(json.loads(file.read_text()))
    return variants


def table(variants: dict[str, list[dict]]) -> str:
    lines = ["| variant | seeds | mean Z (mean of seeds) | per seed | ξ (mean) | per seed |",
             "|---|---|---|---|---|---|"]
    for name, results in variants.items():
        z = [r["mean_awareness"] for r in results]
        xi = [r["connectivity_score"] for r in results]
        lines.append(f"| {name} | {len(results)} | {statistics.fmean(z):.4f} | "
                     f"{', '.join(f'{v:.4f}' for v in z)} | {statistics.fmean(xi):.2f} | "
                     f"{', '.join(f'{v:.2f}' for v in xi)} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(table(rows([Path(a) for a in sys.argv[1:]])))
