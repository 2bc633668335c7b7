"""What a trained team does in each evaluation episode: the episode's mean Z (from its
``results.json``), the period with which the team's positions repeat over the second half of
the episode (None: no period of 60 steps or less), the fraction of agent-steps whose move
undoes the agent's previous move, and, for a residual team, the fraction whose move is not the
prior's. The standard evaluation (argmax actions, collision resolution off, eval seed and
episodes of the run's config); a last line counts the episodes with a period.

    .venv/bin/python experiments/lost_episodes.py RUN_DIR [RUN_DIR ...]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from covrl.envs.grid import HOLD, OPPOSITE
from covrl.evaluation.rollout import make_eval_env
from covrl.learning.checkpoint import load_checkpoint, policy_from_checkpoint
from covrl.learning.policy import PRIOR_ACTION

LONGEST_PERIOD = 60
UNDO = torch.tensor(OPPOSITE)  # the move that undoes each move


@torch.no_grad()
def episodes(run_dir: Path) -> list[tuple[float, int | None, float, float | None]]:
    actor, cfg = policy_from_checkpoint(load_checkpoint(run_dir / "checkpoints" / "last.pt"))
    env = make_eval_env(cfg.env, cfg.eval)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        data = env.rollout(cfg.env.max_steps, actor)
    action = data["agents", "action"]
    departure = (action != data[PRIOR_ACTION]).float().mean(-1) \
        if PRIOR_ACTION in data.keys(True) else None
    last = action[:, :-1]
    reverse = ((action[:, 1:] == UNDO[last]) & (last != HOLD)).float().mean((-1, -2))
    position = data["next", "agents", "position"]
    late = position[:, position.shape[1] // 2:]
    scores = json.loads((run_dir / "results.json").read_text())["per_episode"]["mean_awareness"]
    rows = []
    for e, score in enumerate(scores):
        period = next((p for p in range(1, LONGEST_PERIOD + 1)
                       if torch.equal(late[e, p:], late[e, :-p])), None)
        rows.append((score, period, reverse[e].item(),
                     None if departure is None else departure[e].mean().item()))
    return rows


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        print(Path(arg).name)
        rows = episodes(Path(arg))
        for e, (score, period, reverse, departure) in enumerate(rows):
            prior = "" if departure is None else f"  not the prior's move {departure:.3f}"
            print(f"  episode {e}: mean Z {score:.3f}  period {period}  undoes the last move "
                  f"{reverse:.3f}{prior}")
        cycles = [row for row in rows if row[1] is not None]
        print(f"  {len(cycles)} of {len(rows)} episodes end in a cycle "
              f"({sum(row[1] == 2 for row in cycles)} of period 2)")
