"""How often the formation sweeps (global, one-hop and over the tree) freeze or cycle: the
evaluation's settings (collision resolution off, the shield), EPISODES start states from env
seed SEED; per baseline the
mean awareness of Table I's agent, the episodes whose positions are unchanged over the
second half (frozen) and those that repeat with period 2 there instead (2-cycle).

    .venv/bin/python experiments/formation_freezes.py EPISODES SEED N SIGMA R [W H]
"""

from __future__ import annotations

import sys

import torch
from torchrl.envs.utils import step_mdp

from covrl.baselines.formation import (
    FormationBaseline,
    LocalFormationBaseline,
    TreeFormationBaseline,
)
from covrl.envs import CoverageEnv


@torch.no_grad()
def score(env: CoverageEnv, policy) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    td, steps, positions, z = env.reset(), env.params.max_steps, [], []
    for _ in range(steps):
        td = env.step(policy(td))
        positions.append(td["next", "agents", "position"])
        z.append(td["next", "agents", "mean_z"][..., 0])
        td = step_mdp(td)
    late = torch.stack(positions, 1)[:, steps // 2:]
    frozen = (late[:, 1:] == late[:, :-1]).flatten(2).all(-1).all(-1)
    cycle = (late[:, 2:] == late[:, :-2]).flatten(2).all(-1).all(-1) & ~frozen
    return torch.stack(z, 1).mean(1).max(-1).values, frozen, cycle


if __name__ == "__main__":
    torch.set_num_threads(1)
    episodes, seed, n = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    sigma, comm_range = float(sys.argv[4]), float(sys.argv[5])
    grid = tuple(int(v) for v in sys.argv[6:8]) or (30, 30)
    for baseline in (FormationBaseline, LocalFormationBaseline, TreeFormationBaseline):
        env = CoverageEnv(num_envs=episodes, seed=seed, n_agents=n, sensing_radius=sigma,
                          comm_range=comm_range, grid_size=grid, shield=True,
                          collision_resolution=False)
        mean_z, frozen, cycle = score(env, baseline(env))
        print(f"{baseline.__name__}: mean Z {mean_z.mean():.4f}  frozen {int(frozen.sum())}  "
              f"2-cycle {int(cycle.sum())}  of {episodes}", flush=True)
