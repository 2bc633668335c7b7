"""What the paper's reward (8) pays each baseline, beside the mean awareness it scores: the
evidence that (8b) does not rank controllers the way the evaluation does (docs/training.md,
"What the paper's reward pays for"), and what the refresh reward pays them instead.

    .venv/bin/python experiments/reward_paid.py [N:SIGMA:R ...]     # default: the three target rows

prints, per configuration and baseline, Table I's mean awareness and each reward term summed
over an episode (mean over agents and over the 10 evaluation episodes: eval seed 1000,
collision resolution off, the shield's env as recipe=shared trains in); the last two columns
are the refresh reward's term per step with h_Z = 1 (env.reward=refresh, docs/model.md), on
the scale of the mean awareness, and the overlap of sensing disks per agent and step
(MISSING_disk_overlap.disk_overlap, what env.h_O weighs).
"""

from __future__ import annotations

import sys

import torch

from covrl.baselines import BASELINES
from covrl.envs import CoverageEnv
from covrl.envs.params import CoverageParams
from covrl.envs.rewards import REWARD_TERMS
from covrl.metrics import table1_awareness

ROWS = ["2:7:15", "4:5:5", "6:7:5", "3:6:8"]
STEPS = CoverageParams().max_steps  # the episode length paid() runs


@torch.no_grad()
def paid(n: int, sigma: float, comm: float, name: str, episodes: int = 10,
         reward: str = "paper") -> dict[str, float]:
    env = CoverageEnv(num_envs=episodes, n_agents=n, sensing_radius=sigma, comm_range=comm,
                      shield=True, collision_resolution=False, seed=1000, compile=False,
                      reward=reward, h_Z=1.0, h_O=1.0)
    controller = BASELINES[name](env)
    td = env.reset()
    terms = dict.fromkeys(REWARD_TERMS, 0.0)
    z_mean = []
    for _ in range(env.params.max_steps):
        td = env.step(controller(td))["next"]
        for term in REWARD_TERMS:
            terms[term] += float(td["agents", "info", term].mean())
        z_mean.append(td["agents", "mean_z"][..., 0])
    awareness = table1_awareness(torch.stack(z_mean, 1), td["agents", "z"].flatten(2))
    return {"mean_awareness": float(awareness["mean_awareness"].mean()), **terms}


def main(rows: list[str]) -> None:
    terms = [t for t in REWARD_TERMS if t not in ("awareness", "overlap")]  # not in eq. (8)
    print("| N σ R | baseline | mean Z | " + " | ".join(terms)
          + " | refresh per step | overlap per step |")
    print("|---|---|---|" + "---|" * (len(terms) + 2))
    for row in rows:
        n, sigma, comm = row.split(":")
        for name in ("formation", "greedy"):
            out = paid(int(n), float(sigma), float(comm), name)
            refresh = paid(int(n), float(sigma), float(comm), name, reward="refresh")
            print(f"| {n} {sigma} {comm} | {name} | {out['mean_awareness']:.4f} | "
                  + " | ".join(f"{out[t]:.0f}" for t in terms)
                  + f" | {refresh['awareness'] / STEPS:.4f} | {-out['overlap'] / STEPS:.3f} |")


if __name__ == "__main__":
    main(sys.argv[1:] or ROWS)
