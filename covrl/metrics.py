"""Section IV's metrics: the connectivity score (9) and the Table I awareness statistics."""

from __future__ import annotations

import torch


def cluster_fractions(n_clusters: torch.Tensor, n_agents: int) -> torch.Tensor:
    """P(c) of (9) as fractions: ``[..., T]`` cluster counts -> ``[..., N]`` for c = 1..N."""
    counts = torch.nn.functional.one_hot(n_clusters.long() - 1, n_agents)
    return counts.float().mean(-2)


def connectivity_score(n_clusters: torch.Tensor, n_agents: int,
                       n_alive: torch.Tensor | None = None) -> torch.Tensor:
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
        per_step = torch.where(n > 1, (n - c) / (n - 1).clamp_min(1), 1.0)
        return 100.0 * per_step.mean(-1)
    if n_clusters.numel() and (n_clusters.min() < 1 or n_clusters.max() > n_agents):
        raise ValueError(f"n_clusters must lie in 1..n_agents={n_agents}; got values in "
                         f"{n_clusters.min().item()}..{n_clusters.max().item()}")
    if n_agents == 1:
        return torch.full(n_clusters.shape[:-1], 100.0)
    weight = n_agents - torch.arange(1, n_agents + 1, dtype=torch.float32)
    percent = 100.0 * cluster_fractions(n_clusters, n_agents)
    return (percent * weight).sum(-1) / (n_agents - 1)


def table1_awareness(z_mean: torch.Tensor, z_final: torch.Tensor,
                     eligible: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """Table I awareness of each episode, from the agent with the highest mean awareness.

    ``z_mean``: ``[E, T, N]`` mean of Z over cells at each step; ``z_final``: ``[E, N, M]``
    Z of every cell at the final step; ``eligible [E, N]``: the agents that may be chosen
    (None: all; the evaluation passes the agents still working at the end). Returns
    ``min_awareness``, ``max_awareness`` (over cells, final step) and ``mean_awareness``
    (over cells and steps), each ``[E]``, and ``best_agent [E]``.
    """
    per_agent = z_mean.mean(1)  # [E, N]
    ranked = per_agent if eligible is None else per_agent.masked_fill(~eligible, -torch.inf)
    best = ranked.argmax(-1)
    final = z_final[torch.arange(len(best)), best]  # [E, M]
    return {
        "min_awareness": final.min(-1).values,
        "max_awareness": final.max(-1).values,
        "mean_awareness": per_agent.gather(1, best[:, None]).squeeze(1),
        "best_agent": best,
    }
