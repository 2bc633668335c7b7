"""The communication graph of section II-A: links, reachability, clusters and lambda_2."""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import torch

from covrl.envs.grid import off_diagonal, pairwise_sq_dist


def pair_alive(alive: torch.Tensor) -> torch.Tensor:
    """``[B, N, N]``: both agents of the pair work."""
    return alive.unsqueeze(-1) & alive.unsqueeze(-2)


def comm_graph(position: torch.Tensor, comm_d2: int,
               alive: torch.Tensor | None = None) -> torch.Tensor:
    """Adjacency A of section II-A: ``a_ij = 1`` iff ``i != j``, within R and both work
    (``alive [B, N]``; a failed agent has no links). ``[B, N, N]``."""
    linked = (pairwise_sq_dist(position) <= comm_d2) & off_diagonal(position.shape[1],
                                                                     position.device)
    return linked if alive is None else linked & pair_alive(alive)


def reachability(adjacency: torch.Tensor) -> torch.Tensor:
    """Transitive closure of ``A + I`` by ceil(log2(N-1)) boolean squarings. ``[B, N, N]``."""
    n = adjacency.shape[-1]
    reach = (adjacency | ~off_diagonal(n, adjacency.device)).float()
    for _ in range(math.ceil(math.log2(n - 1)) if n > 2 else 0):
        reach = (reach @ reach).clamp_max(1.0)
    return reach > 0


def n_clusters(reach: torch.Tensor, alive: torch.Tensor | None = None) -> torch.Tensor:
    """Number of connected components of the working agents ``[B]``: working agents that
    reach no lower-indexed agent (0 when every agent has failed)."""
    n = reach.shape[-1]
    lower = torch.ones(n, n, dtype=torch.bool, device=reach.device).tril(-1)
    first = ~(reach & lower).any(-1)
    return (first if alive is None else first & alive).sum(-1)


class Graph(NamedTuple):
    """The communication graph of section II-A on one set of positions.

    adjacency: [B, N, N] bool, A without the diagonal; reach: [B, N, N] bool, the transitive
    closure of A + I; connected: [B] bool, the working agents form one component (decided
    exactly, not from lambda_2; a team of one or none is connected).
    """

    adjacency: torch.Tensor
    reach: torch.Tensor
    connected: torch.Tensor


def graph(position: torch.Tensor, comm_d2: int, alive: torch.Tensor | None = None) -> Graph:
    """Adjacency, reachability and connectedness of positions ``[B, N, 2]``, over the
    working agents (``alive [B, N]``; None: all)."""
    adjacency = comm_graph(position, comm_d2, alive)
    reach = reachability(adjacency)
    pairs = reach if alive is None else reach | ~pair_alive(alive)  # pairs that must link
    return Graph(adjacency, reach, pairs.flatten(1).all(-1))


TABLE_AGENTS = 6  # lambda_2 is looked up for up to this many agents: 2**15 graphs at 6


def graph_code(adjacency: torch.Tensor) -> torch.Tensor:
    """Each graph ``[B, N, N]`` as one number ``[B]`` int64: bit ``k`` is the k-th pair
    ``i < j`` (row by row), set where the two are linked."""
    n = adjacency.shape[-1]
    i, j = torch.triu_indices(n, n, 1, device=adjacency.device)
    bits = adjacency[:, i, j].long()
    return (bits << torch.arange(bits.shape[-1], device=adjacency.device)).sum(-1)


def graph_of_code(code: torch.Tensor, n: int) -> torch.Tensor:
    """The graphs ``[K, N, N]`` bool (symmetric, no self-links) that :func:`graph_code`
    numbers ``code [K]``."""
    i, j = torch.triu_indices(n, n, 1, device=code.device)
    bits = (code.unsqueeze(-1) >> torch.arange(i.numel(), device=code.device)) & 1
    adjacency = torch.zeros(code.shape[0], n, n, dtype=torch.bool, device=code.device)
    adjacency[:, i, j] = bits.bool()
    return adjacency | adjacency.transpose(1, 2)


@functools.cache
def fiedler_table(n: int) -> torch.Tensor:
    """lambda_2 of the Laplacian of every graph on ``n`` agents, indexed by
    :func:`graph_code`, ``[2**(n(n-1)/2)]`` float32, solved once per ``n`` in float64
    (0.1-0.2 s at n = 6). Looking it up spares a step the batched ``eigvalsh`` of N x N
    matrices, 9-16% of a compiled step at B = 1024, N = 4."""
    a = graph_of_code(torch.arange(2 ** (n * (n - 1) // 2)), n).double()
    return torch.linalg.eigvalsh(torch.diag_embed(a.sum(-1)) - a)[:, 1].float()


def fiedler(adjacency: torch.Tensor, connected: torch.Tensor,
            alive: torch.Tensor | None = None, table: torch.Tensor | None = None) -> torch.Tensor:
    """lambda_2 of ``L = Delta - A`` over the working agents ``[B]``; exactly 0 where that
    graph is disconnected or has fewer than two agents, so that connected <=> lambda_2 > 0
    holds without an eigenvalue tolerance for two agents or more.

    ``table``, :func:`fiedler_table` of N, is read instead of solving wherever every agent
    works, so that a team reports the same lambda_2 whether or not failures are possible.
    Where one has failed it has no links; its diagonal entry is set to N + 1, above every
    eigenvalue of a Laplacian on N nodes (at most N), so that the two smallest eigenvalues
    are those of the working agents' Laplacian."""
    n = adjacency.shape[-1]
    if n == 1:
        return torch.zeros(adjacency.shape[0], device=adjacency.device)
    looked_up = None if table is None else table.to(adjacency.device)[graph_code(adjacency)]
    if looked_up is not None and alive is None:
        return torch.where(connected, looked_up, torch.zeros_like(looked_up))
    a = adjacency.float()
    degree = a.sum(-1)
    if alive is not None:
        degree = degree + (~alive).float() * (n + 1)
        connected = connected & (alive.sum(-1) >= 2)
    lambda2 = torch.linalg.eigvalsh(torch.diag_embed(degree) - a)[:, 1]
    if looked_up is not None:
        lambda2 = torch.where(alive.all(-1), looked_up, lambda2)
    return torch.where(connected, lambda2, torch.zeros_like(lambda2))

