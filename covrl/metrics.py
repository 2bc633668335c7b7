"""Section IV's metrics, and the one registry of what a run reports.

:data:`METRICS` names every per-episode metric an evaluation writes to ``results.json``; the
evaluation computes each from its entry, the training log, the report's tables and the
aggregate read their titles, digits and direction from it. A new metric is one entry here.

Torch-free on import (the math below uses tensor methods only), so the report, which reads
JSON and CSV files, can read the registry without loading torch.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


def cluster_fractions(n_clusters, n_agents: int):
    """P(c) of (9) as fractions: ``[..., T]`` cluster counts -> ``[..., N]`` for c = 1..N."""
    c = n_clusters.new_tensor(range(1, n_agents + 1))
    return (n_clusters.unsqueeze(-1) == c).float().mean(-2)


def connectivity_score(n_clusters, n_agents: int, n_alive=None):
    """Eq. (9): ``xi = sum_c (N - c) P(c) / (N - 1)`` with P(c) in percent, so 0..100.

    ``n_clusters``: any shape, last dim = time. 100 for a single agent (always connected).
    ``n_alive`` (same shape; None: all N work): where agents have failed, each step scores
    ``(N_k - c_k) / (N_k - 1)`` over its ``N_k`` working agents (1 for ``N_k <= 1``) and xi is
    the mean over time in percent, which is (9) where ``N_k = N``.
    """
    if n_alive is not None and bool((n_alive != n_agents).any()):
        if bool(((n_clusters < (n_alive > 0).long()) | (n_clusters > n_alive)).any()):
            raise ValueError("n_clusters must lie in 1..n_alive where an agent works (0 where "
                             "none does)")
        n, c = n_alive.float(), n_clusters.float()
        per_step = ((n - c) / (n - 1).clamp_min(1)).where(n > 1, 1.0)
        return 100.0 * per_step.mean(-1)
    if n_clusters.numel() and (n_clusters.min() < 1 or n_clusters.max() > n_agents):
        raise ValueError(f"n_clusters must lie in 1..n_agents={n_agents}; got values in "
                         f"{n_clusters.min().item()}..{n_clusters.max().item()}")
    if n_agents == 1:
        return n_clusters.new_full(n_clusters.shape[:-1], 100).float()
    weight = n_agents - n_clusters.new_tensor(range(1, n_agents + 1)).float()
    percent = 100.0 * cluster_fractions(n_clusters, n_agents)
    return (percent * weight).sum(-1) / (n_agents - 1)


def table1_awareness(z_mean, z_final, eligible=None) -> dict:
    """Table I awareness of each episode, from the agent with the highest mean awareness.

    ``z_mean``: ``[E, T, N]`` mean of Z over cells at each step; ``z_final``: ``[E, N, M]``
    Z of every cell at the final step; ``eligible [E, N]``: the agents that may be chosen
    (None: all; the evaluation passes the agents still working at the end). Returns
    ``min_awareness``, ``max_awareness`` (over cells, final step) and ``mean_awareness``
    (over cells and steps), each ``[E]``, and ``best_agent [E]``.
    """
    per_agent = z_mean.mean(1)  # [E, N]
    ranked = per_agent if eligible is None else per_agent.masked_fill(~eligible, -float("inf"))
    best = ranked.argmax(-1)
    final = z_final.gather(1, best[:, None, None].expand(-1, 1, z_final.shape[-1])).squeeze(1)
    return {
        "min_awareness": final.min(-1).values,
        "max_awareness": final.max(-1).values,
        "mean_awareness": per_agent.gather(1, best[:, None]).squeeze(1),
        "best_agent": best,
    }


@dataclass(frozen=True)
class Episodes:
    """What the registry's metrics read, for ``E`` evaluation episodes of ``T`` steps.

    ``stats``: the rollout's tensors (``n_clusters [E, T]``, ``alive [E, T, N]``,
    ``collided [E, T, N]``, ``lambda2 [E, T]``, ``reward [E, T, N]``, ``z_mean [E, T, N]``);
    ``z_final [E, N, M]`` and ``revisit_age [E, N, M]`` over the free cells only;
    ``table1``: :func:`table1_awareness` of the agents still working at the end (of all, if
    none is), its ``best_agent [E]`` the Table I agent; ``n_agents`` N.
    """

    stats: dict
    z_final: object
    revisit_age: object
    table1: dict
    n_agents: int

    @classmethod
    def of(cls, stats: dict, z_final, revisit_age, n_agents: int) -> Episodes:
        end = stats["alive"][:, -1]
        working = end | ~end.any(-1, keepdim=True)
        return cls(stats, z_final, revisit_age,
                   table1_awareness(stats["z_mean"], z_final, working), n_agents)

    @property
    def best(self):
        return self.table1["best_agent"]

    def of_best(self, per_agent):
        """``per_agent [E, N, ...]`` at each episode's Table I agent: ``[E, ...]``."""
        index = self.best.reshape(-1, *([1] * (per_agent.dim() - 1)))
        return per_agent.gather(1, index.expand(-1, 1, *per_agent.shape[2:])).squeeze(1)


@dataclass(frozen=True)
class Metric:
    """One per-episode metric: ``of(episodes) -> [E]``; ``title`` and ``digits`` as tables
    show it; ``table``: ``"table1"`` (the paper's columns) or ``"extra"`` (beyond the paper)."""

    title: str
    digits: int
    of: Callable[[Episodes], object]
    table: str = "extra"
    higher_is_better: bool = True


METRICS: dict[str, Metric] = {
    "min_awareness": Metric("min Z(k_end)", 4, lambda e: e.table1["min_awareness"], "table1"),
    "max_awareness": Metric("max Z(k_end)", 4, lambda e: e.table1["max_awareness"], "table1"),
    "mean_awareness": Metric("mean Z", 4, lambda e: e.table1["mean_awareness"], "table1"),
    "connectivity_score": Metric(  # eq. (9), over the working agents
        "ξ (0–100)", 3, lambda e: connectivity_score(e.stats["n_clusters"], e.n_agents,
                                                     e.stats["alive"].sum(-1)), "table1"),
    "connected_fraction": Metric("steps connected (fraction)", 4,
                                 lambda e: (e.stats["n_clusters"] <= 1).float().mean(-1)),
    "cells_above_0.9": Metric("cells with Z > 0.9 at end (fraction)", 4,
                              lambda e: (e.of_best(e.z_final) > 0.9).float().mean(-1)),
    "revisit_interval": Metric("revisit interval (steps)", 2,
                               lambda e: e.of_best(e.revisit_age).float().mean(-1),
                               higher_is_better=False),
    "collisions": Metric("collisions per episode", 2,
                         lambda e: e.stats["collided"].float().sum((1, 2)),
                         higher_is_better=False),
    "mean_lambda2": Metric("mean λ2", 3, lambda e: e.stats["lambda2"].mean(-1)),
    "episode_reward": Metric("episode reward", 1,
                             lambda e: e.stats["reward"].sum(1).mean(-1)),
}
