"""Greedy deficit seeking made decentralised, scored beside the greedy baseline.

``covrl.baselines.greedy`` keeps its team connected by a sequential look-ahead on every
agent's position (agent i checks its move against the moves agents < i already chose). Here
each agent instead takes, among the moves the connectivity shield allows it
(:func:`covrl.envs.shield.action_mask`: its own and its linked neighbours' positions), the
one greedy's ranking prefers: toward its target, else toward its linked neighbours, else
hold. All agents decide at once. Would it make a decentralised prior for a residual policy?

    .venv/bin/python experiments/shielded_greedy.py [env.n_agents=4 ...]

Without overrides: the twelve Table I rows and the held-out N = 3, sigma = 6, R = 8; the
standard evaluation (10 episodes, eval seed 1000, collision resolution off).
"""

import sys

import torch

from covrl.baselines.greedy import GreedyBaseline
from covrl.config import compose_config
from covrl.envs import CoverageEnv
from covrl.envs.coverage import env_kwargs, working_agents
from covrl.envs.graph import comm_graph
from covrl.envs.shield import action_mask
from covrl.evaluation.rollout import evaluate


class ShieldedGreedy(GreedyBaseline):
    """Greedy's targets and move ranking; the shield's mask in place of its look-ahead."""

    def forward(self, td):
        position = td.get(("agents", "position"))
        b, n, _ = position.shape
        alive = working_agents(td)
        candidate, progress = self.progress(position, td.get(("agents", "z")).flatten(2))
        offset = candidate.unsqueeze(3) - position.view(b, 1, 1, n, 2)  # [B, N, 5, N, 2]
        linked = comm_graph(position, self.comm_d2, alive).unsqueeze(2)  # [B, N, 1, N]
        pull = ((offset * offset).sum(-1) * linked).sum(-1)  # [B, N, 5]
        key = self.rank(progress, pull)
        allowed = action_mask(position, self.width, self.height, self.comm_d2, alive)
        action = key.masked_fill(~allowed, torch.iinfo(key.dtype).max).argmin(-1)
        return td.set(("agents", "action"), action)


def score(overrides: list[str]) -> str:
    cfg = compose_config("baseline", ["baseline=greedy", *overrides])
    env = CoverageEnv(num_envs=1, **env_kwargs(cfg.env))
    scores = []
    for controller in (ShieldedGreedy(env), GreedyBaseline(env)):
        result = evaluate(controller, cfg.env, cfg.eval, "cpu", None, progress=False)
        scores.append(f"{result['mean_awareness']:.4f} / {result['connectivity_score']:.1f}")
    return f"{' '.join(overrides)}: shielded greedy {scores[0]}, greedy {scores[1]}"


torch.set_num_threads(1)
rows = [[f"env.n_agents={n}", f"env.sensing_radius={s}", f"env.comm_range={r}"]
        for n in (2, 4, 6) for s in (5.0, 7.0) for r in (5.0, 15.0)]
rows.append(["env.n_agents=3", "env.sensing_radius=6.0", "env.comm_range=8.0"])
for row in [sys.argv[1:]] if sys.argv[1:] else rows:
    print(score(row), flush=True)
