"""Section IV's metrics: the connectivity score (9) and the Table I awareness statistics."""

from __future__ import annotations

import torch


def cluster_fractions(n_clusters: torch.Tensor, n_agents: int) -> torch.Tensor:
    """P(c) of (9) as fractions: ``[..., T]`` cluster counts -> ``[..., N]`` for c = 1..N."""
    counts = torch.nn.functional.one_hot(n_clusters.long() - 1, n_agents)
    return counts.float().mean(-2)


def connectivity_score(n_clusters: torch.Tensor, n_agents: int) -> torch.Tensor:
    """Eq. (9): ``xi = sum_c (N - c) P(c) / (N - 1)`` with P(c) in percent, so 0..100.

    ``n_clusters``: any shape, last dim = time. 100 for a single agent (always connected).
    """
    if n_clusters.numel() and (n_clusters.min() < 1 or n_clusters.max() > n_agents):
        raise ValueError(f"n_clusters must lie in 1..n_agents={n_agents}; got values in "
                         f"{n_clusters.min().item()}..{n_clusters.max().item()}")
    if n_agents == 1:
        return torch.full(n_clusters.shape[:-1], 100.0)
    weight = n_agents - torch.arange(1, n_agents + 1, dtype=torch.float32)
    percent = 100.0 * cluster_fractions(n_clusters, n_agents)
    return (percent * weight).sum(-1) / (n_agents - 1)


def table1_awareness(z_mean: torch.Tensor, z_final: torch.Tensor) -> dict[str, torch.Tensor]:
    """Table I awareness of each episode, from the agent with the highest mean awareness.

    ``z_mean``: ``[E, T, N]`` mean of Z over cells at each step; ``z_final``: ``[E, N, M]``
    Z of every cell at the final step. Returns ``min_awareness``, ``max_awareness`` (over
    cells, final step) and ``mean_awareness`` (over cells and steps), each ``[E]``, and
    ``best_agent [E]``.
    """
    per_agent = z_mean.mean(1)  # [E, N]
    best = per_agent.argmax(-1)
    final = z_final[torch.arange(len(best)), best]  # [E, M]
    return {
        "min_awareness": final.min(-1).values,
        "max_awareness": final.max(-1).values,
        "mean_awareness": per_agent.gather(1, best[:, None]).squeeze(1),
        "best_agent": best,
    }
