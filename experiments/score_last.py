"""Score the *last* actor of runs that select one (``train.select_every``), the control of a
selection experiment: ``covrl-evaluate`` scores the selected actor, this the one training
ended with, by the same protocol. Writes ``<run>/last_eval<E>_seed<S>/evaluation.json``,
which ``experiments/export_runs.py`` copies with the run.

    .venv/bin/python experiments/score_last.py RUN [RUN ...] [--episodes 100] [--seed 2000]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from omegaconf import OmegaConf

from covrl.atomic import write_json_atomic
from covrl.evaluation.rollout import evaluate
from covrl.learning.checkpoint import load_checkpoint, policy_from_checkpoint
from covrl.learning.policy import RolloutPolicy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=2000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    for run in args.runs:
        saved = load_checkpoint(run / "checkpoints" / "last.pt")
        actor, cfg = policy_from_checkpoint({**saved, "selection": None})  # the last actor
        eval_cfg = OmegaConf.merge(cfg.eval, {"episodes": args.episodes, "seed": args.seed,
                                              "gif": False})
        result = evaluate(RolloutPolicy(actor), cfg.env, eval_cfg, progress=False)
        out = run / f"last_eval{args.episodes}_seed{args.seed}"
        out.mkdir(exist_ok=True)
        write_json_atomic(out / "evaluation.json", {**result, "actor": "last",
                                                    "iteration": saved["iteration"]})
        print(f"{run.name}: last actor {result['mean_awareness']:.4f} "
              f"(xi {result['connectivity_score']:.1f})", flush=True)


if __name__ == "__main__":
    main()
