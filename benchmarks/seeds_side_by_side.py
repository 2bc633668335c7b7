"""Seeds side by side (``train.seeds=[0,1,2]``) against one seed, at the same settings.

For each recipe it trains one seed (``train.seed=0``) and then the three seeds in one process,
each a whole ``covrl.learning.loop.train`` run (compiling, selection and evaluation
included) of ``--episodes`` episodes, after an untimed one-iteration warm-up of each (so both
read their compiled step from inductor's disk cache, as a sweep's every run but its first
does). It prints each run's wall time, the mean seconds of an iteration after the first
(collection and update, from the runs' logs), and the ratios; the target is the three seeds
in <= 1.4x one seed's wall time. Asserts nothing.

    .venv/bin/python benchmarks/seeds_side_by_side.py [--episodes 50] [--threads 2]
        [--recipes paper tree_residual_ippo_v1 tree_residual_mappo_v1]
"""

from __future__ import annotations

import argparse
import csv
import os
import tempfile
from pathlib import Path

import torch

from covrl.config import compose_config
from covrl.learning.loop import train
from covrl.runs import start

SEEDS = [0, 1, 2]
TARGET = 1.4


def iteration_seconds(run: Path) -> float:
    """Mean seconds of an iteration after the first: collection + update, from its logs."""
    parts = []
    for name in ("collect_seconds", "update_seconds"):
        (file,) = run.rglob(f"time/{name}.csv")
        with open(file) as f:
            parts.append([float(row[1]) for row in csv.reader(f) if row][1:])
    total = [a + b for a, b in zip(*parts, strict=True)]
    return sum(total) / len(total) if total else float("nan")


def run(recipe: str, episodes: int, seeds: list[int] | None, out: Path) -> tuple[float, float]:
    """Wall seconds of one run and its mean iteration seconds."""
    cfg = compose_config("config", [f"recipe={recipe}", f"train.episodes={episodes}",
                                    "logger=csv", "eval.gif=false",
                                    *([f"train.seeds={seeds}"] if seeds else [])])
    start(cfg)
    result = train(cfg, out)
    first = result["results"][0] if seeds else result
    return first["wall_seconds"], iteration_seconds(out / "seed0" if seeds else out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--recipes", nargs="+",
                        default=["paper", "tree_residual_ippo_v1", "tree_residual_mappo_v1"])
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"load average at the start: {os.getloadavg()}; torch threads {args.threads}; "
          f"{args.episodes} episodes a run")
    print(f"{'recipe':<24} {'one seed s':>10} {'3 seeds s':>10} {'ratio':>6} "
          f"{'it. 1 seed':>10} {'it. 3 seeds':>11} {'ratio':>6}  target: 3 seeds <= "
          f"{TARGET}x one")
    with tempfile.TemporaryDirectory() as tmp:
        for recipe in args.recipes:
            one_iteration = compose_config("config", [f"recipe={recipe}"]).train.num_envs
            for seeds in (None, SEEDS):  # warm-up: one iteration of each shape
                run(recipe, one_iteration, seeds, Path(tmp) / f"warm_{recipe}_{bool(seeds)}")
            one, one_it = run(recipe, args.episodes, None, Path(tmp) / f"{recipe}_one")
            three, three_it = run(recipe, args.episodes, SEEDS, Path(tmp) / f"{recipe}_three")
            verdict = "PASS" if three / one <= TARGET else "MISS"
            print(f"{recipe:<24} {one:>10.1f} {three:>10.1f} {three / one:>6.2f} "
                  f"{one_it:>10.2f} {three_it:>11.2f} {three_it / one_it:>6.2f}  {verdict}",
                  flush=True)
    print(f"load average at the end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
