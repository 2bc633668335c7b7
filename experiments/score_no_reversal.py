"""Score saved students with the rule ``model.no_reversal`` added at evaluation (no agent
undoes its own last move; it needs ``env.last_move=true`` in the run), beside the same
actor without it, by the same protocol: does the rule alone remove the two-step cycles a
deterministic student falls into (journal note 67)? Writes
``<run>/no_reversal_eval<E>_seed<S>[_sampled]/evaluation.json``, which
``experiments/export_runs.py`` copies with the run.

    .venv/bin/python experiments/score_no_reversal.py RUN [RUN ...] [--episodes 50] \
        [--seed 2000] [--sample]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from omegaconf import OmegaConf

from covrl.atomic import write_json_atomic
from covrl.evaluation.rollout import evaluate
from covrl.learning.checkpoint import load_checkpoint, policy_from_checkpoint, selected_actor
from covrl.learning.policy import RolloutPolicy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=2000)
    parser.add_argument("--sample", action="store_true", help="sample the moves")
    args = parser.parse_args()
    torch.set_num_threads(1)
    for run in args.runs:
        saved = load_checkpoint(run / "checkpoints" / "last.pt")
        config = OmegaConf.create(saved["config"])
        config.model.no_reversal = True
        # the rule wraps the logits module: its weights sit one level down
        weights = {k.replace("module.0.", "module.0.logits.", 1): v
                   for k, v in selected_actor(saved).items()}
        actor, cfg = policy_from_checkpoint(
            {**saved, "selection": None, "actor": weights,
             "config": OmegaConf.to_container(config)})
        eval_cfg = OmegaConf.merge(cfg.eval, {"episodes": args.episodes, "seed": args.seed,
                                              "gif": False, "sample": args.sample})
        result = evaluate(RolloutPolicy(actor), cfg.env, eval_cfg, progress=False)
        out = run / (f"no_reversal_eval{args.episodes}_seed{args.seed}"
                     + ("_sampled" if args.sample else ""))
        out.mkdir(exist_ok=True)
        write_json_atomic(out / "evaluation.json", {**result, "rule": "no_reversal",
                                                    "sample": args.sample})
        print(f"{run.name}: with no_reversal{' (sampled)' if args.sample else ''} "
              f"{result['mean_awareness']:.4f} (xi {result['connectivity_score']:.1f})")


if __name__ == "__main__":
    main()
