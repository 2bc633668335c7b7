"""What a trained residual team does in each evaluation episode: the episode's mean Z (from
its ``results.json``), the period with which the team's positions repeat over the second half
of the episode (None: no period of 60 steps or less), and the fraction of agent-steps whose
move is not the prior's. The standard evaluation (argmax actions, collision resolution off,
eval seed and episodes of the run's config).

    .venv/bin/python experiments/lost_episodes.py RUN_DIR [RUN_DIR ...]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from covrl.evaluation.rollout import make_eval_env
from covrl.learning.checkpoint import load_checkpoint, policy_from_checkpoint
from covrl.learning.policy import PRIOR_ACTION

LONGEST_PERIOD = 60


@torch.no_grad()
def episodes(run_dir: Path) -> list[tuple[float, int | None, float]]:
    actor, cfg = policy_from_checkpoint(load_checkpoint(run_dir / "checkpoints" / "last.pt"))
    env = make_eval_env(cfg.env, cfg.eval)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        data = env.rollout(cfg.env.max_steps, actor)
    departure = (data["agents", "action"] != data[PRIOR_ACTION]).float().mean(-1)
    position = data["next", "agents", "position"]
    late = position[:, position.shape[1] // 2:]
    scores = json.loads((run_dir / "results.json").read_text())["per_episode"]["mean_awareness"]
    rows = []
    for e, score in enumerate(scores):
        period = next((p for p in range(1, LONGEST_PERIOD + 1)
                       if torch.equal(late[e, p:], late[e, :-p])), None)
        rows.append((score, period, departure[e].mean().item()))
    return rows


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        print(Path(arg).name)
        for e, (score, period, departure) in enumerate(episodes(Path(arg))):
            print(f"  episode {e}: mean Z {score:.3f}  period {period}  "
                  f"not the prior's move {departure:.3f}")
