"""Why parameter sharing keeps the paper's teams together: how often every agent of a trained
team picks the same move, over the 10 evaluation episodes of its results.

    .venv/bin/python experiments/action_agreement.py RUN_DIR [RUN_DIR ...]

prints, per run, the fraction of steps at which all agents take the same action (overall and
at the steps where the team is connected), the fraction of holds, and the fraction of steps
connected (argmax actions, collision resolution off, as the evaluation); for a residual policy
(``model.prior``) also the fraction of agent-steps whose move is the prior's.
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from covrl.evaluation.rollout import make_eval_env
from covrl.learning.checkpoint import load_checkpoint, policy_from_checkpoint
from covrl.learning.policy import PRIOR_ACTION

HOLD = 4


@torch.no_grad()
def agreement(run_dir: Path) -> dict[str, float]:
    actor, cfg = policy_from_checkpoint(load_checkpoint(run_dir / "checkpoints" / "last.pt"))
    env = make_eval_env(cfg.env, cfg.eval)
    td = env.reset()
    same, hold, connected, prior = [], [], [], []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(cfg.env.max_steps):
            td = actor(td)
            action = td["agents", "action"]
            same.append((action == action[:, :1]).all(-1).float())
            hold.append((action == HOLD).float().mean(-1))
            if PRIOR_ACTION in td.keys(True):
                prior.append((action == td[PRIOR_ACTION]).float().mean(-1))
            td = env.step(td)
            connected.append(td["next", "connected"][:, 0].float())
            td = step_mdp(td)
    same, hold, connected = (torch.stack(x, 1) for x in (same, hold, connected))
    row = {"same_action": same.mean().item(),
           "same_action_when_connected": ((same * connected).sum() / connected.sum()).item(),
           "hold": hold.mean().item(), "connected": connected.mean().item()}
    if prior:
        row["prior_move"] = torch.stack(prior, 1).mean().item()
    return row


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        row = agreement(Path(arg))
        print(Path(arg).name, "  ".join(f"{k}={v:.3f}" for k, v in row.items()))
