"""The connectivity shield: for each agent, the moves after which no joint choice of allowed
moves can disconnect the team.

Guarantee (collision resolution off): if every agent takes any move its mask allows, every
edge of the relative neighbourhood graph (RNG) of the current communication graph survives
the step, and since the RNG contains a minimum spanning tree of the graph, a connected team
stays connected. Holding is always allowed, so no mask is empty.

- The RNG keeps a link (i, j) unless some agent k is strictly closer to both i and j than
  they are to each other. Such a k is a neighbour of i and of j, so each agent decides the
  RNG links it is part of from its own and its neighbours' positions: the shield is
  decentralised, one hop.
- A link whose squared length d2 satisfies ``(sqrt(d2) + 2)**2 <= comm_d2`` survives any
  moves (each end moves at most one cell): it is *slack* and constrains nothing.
- On a *tight* RNG link, each end may only hold or step along an axis toward the other end.
  With ``delta = q_j - q_i`` (integer cells) and unit moves ``d_i`` (toward j or 0) and
  ``d_j`` (toward i or 0), ``|delta + d_j - d_i|^2 <= |delta|^2``: the link never lengthens.

Moves that would leave D are masked too (they would be refused and penalised by 8d). Failed
agents are out of the graph: they witness no link and constrain nobody, and their own mask
allows only holding (what the env makes them do).
"""

from __future__ import annotations

import math

import torch

from covrl.envs.grid import MOVES, off_diagonal, pairwise_offset, pairwise_sq_dist


def slack_sq_cells(comm_d2: int) -> int:
    """Largest squared length ``s`` with ``(sqrt(s) + 2)**2 <= comm_d2`` (-1 if none)."""
    if comm_d2 < 4:
        return -1
    s = math.floor((math.sqrt(comm_d2) - 2.0) ** 2) + 1
    while s >= 0 and s + 4 * math.sqrt(s) + 4 > comm_d2:
        s -= 1
    return s


def rng_links(position: torch.Tensor, comm_d2: int,
              alive: torch.Tensor | None = None) -> torch.Tensor:
    """Links of the relative neighbourhood graph of the communication graph ``[B, N, N]``:
    ``i != j`` within R, and no ``k`` with ``d2(i, k) < d2(i, j)`` and ``d2(j, k) < d2(i, j)``;
    over the working agents (``alive [B, N]``; None: all).

    The ``[B, N, N, N]`` comparison is small for the team sizes of this model (N <= 16).
    """
    d2 = pairwise_sq_dist(position)
    linked = (d2 <= comm_d2) & off_diagonal(position.shape[1], position.device)
    edge = d2.unsqueeze(-1)  # [B, i, j, 1]
    witness = (d2.unsqueeze(2) < edge) & (d2.unsqueeze(1) < edge)  # [B, i, j, k]
    if alive is not None:
        linked = linked & alive.unsqueeze(-1) & alive.unsqueeze(-2)
        witness = witness & alive[:, None, None, :]
    return linked & ~witness.any(-1)


def action_mask(position: torch.Tensor, width: int, height: int, comm_d2: int,
                alive: torch.Tensor | None = None) -> torch.Tensor:
    """Allowed moves ``[B, N, 5]`` bool (the order of eq. 6); hold is always allowed, and
    the only move of a failed agent (``alive [B, N]`` False; None: all work)."""
    moves = torch.tensor(MOVES, device=position.device)  # [5, 2]
    target = position.unsqueeze(2) + moves  # [B, N, 5, 2]
    size = torch.tensor((width, height), device=position.device)
    inside = ((target >= 0) & (target < size)).all(-1)
    d2 = pairwise_sq_dist(position)
    tight = rng_links(position, comm_d2, alive) & (d2 > slack_sq_cells(comm_d2))  # [B, N, N]
    delta = pairwise_offset(position)
    toward = (delta.unsqueeze(3) * moves).sum(-1) > 0  # [B, i, j, 5]; hold: 0, not toward
    toward[..., -1] = True
    keeps = (~tight.unsqueeze(-1) | toward).all(2)  # [B, N, 5]
    allowed = keeps & inside
    if alive is not None:
        allowed = torch.where(alive.unsqueeze(-1), allowed, (moves == 0).all(-1))
    return allowed
