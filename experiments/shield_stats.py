"""The shield in use: under uniformly random allowed moves from random connected starts, how
many env-steps disconnect the team (with and without collision resolution), how many moves an
agent is allowed on average, and how often only hold. The numbers in docs/model.md.

    .venv/bin/python experiments/shield_stats.py
"""

from __future__ import annotations

import torch
from torchrl.envs.utils import step_mdp

from covrl.envs import CoverageEnv

SETTINGS = [(4, 5.0, False), (6, 5.0, False), (6, 15.0, False), (4, 5.0, True), (6, 5.0, True),
            (2, 5.0, True)]  # (N, R in m, collision resolution); 30 x 30, 64 envs, 300 steps


def stats(n_agents: int, comm_range: float, resolution: bool, steps: int = 300) -> str:
    env = CoverageEnv(num_envs=64, n_agents=n_agents, comm_range=comm_range,
                      collision_resolution=resolution, shield=True, seed=3, max_steps=1000)
    g = torch.Generator().manual_seed(0)
    td, allowed, disconnected = env.reset(), [], 0
    for _ in range(steps):
        mask = td["agents", "action_mask"]
        score = torch.rand(mask.shape, generator=g).masked_fill(~mask, -1.0)
        td = env.step(td.set(("agents", "action"), score.argmax(-1)))
        disconnected += int((~td["next", "connected"]).sum())
        allowed.append(mask.sum(-1).float())
        td = step_mdp(td)
    allowed = torch.stack(allowed)
    return (f"N={n_agents} R={comm_range} resolution={resolution}: only hold "
            f"{(allowed == 1).float().mean():.3f}, mean allowed {allowed.mean():.2f}, "
            f"disconnected env-steps {disconnected} / {64 * steps}")


if __name__ == "__main__":
    for setting in SETTINGS:
        print(stats(*setting))
