"""The connectivity shield: for each agent, the moves after which no joint choice of allowed
moves can disconnect the team.

Guarantee (collision resolution off): if every agent takes any move its mask allows, every
edge of the relative neighbourhood graph (RNG) of the current communication graph survives the
step, and since the RNG contains a minimum spanning tree of the graph, a connected team stays
connected. Holding is always allowed, so no mask is empty. A move the env refuses (out of D,
into an obstacle) leaves the agent where it was, which is holding, so obstacles keep the
guarantee; collision resolution's NE/SW displacement does not (docs/model.md has its measured
rate).

- The RNG keeps a link (i, j) unless some agent k is strictly closer to both i and j than
  they are to each other. Such a k is a neighbour of i and of j, so each agent decides the
  RNG links it is part of from its own and its neighbours' positions: the shield is
  decentralised, one hop.
- Each RNG link allows each of its ends a set of moves that depends only on the link's offset
  ``delta = q_j - q_i`` (integer cells), which both ends know: ``S(delta)`` for i and
  ``S(-delta) = -S(delta)`` for j (:func:`link_moves`). Any pair of moves from the two sets,
  hold included, keeps the link: ``|delta - s - s'|^2 <= comm_d2`` for all ``s, s'`` in
  ``S(delta)`` and hold. Of the sets that contain every axis move toward the other end (which
  never lengthen the link), ``S(delta)`` is a largest one: a short link allows all moves, and a
  link of length R only holds and moves toward. So an agent may also step sideways or away
  where the link's length leaves room for both ends to do so at once.
- Agent i's mask is the intersection of its sets over its RNG links, and the moves that stay
  in D (the others would be refused and penalised by 8d).

Failed agents are out of the graph: they witness no link and constrain nobody, and their own
mask allows only holding (what the env makes them do).
"""

from __future__ import annotations

import functools
import math

import torch

from covrl.envs.grid import MOVES, OPPOSITE, off_diagonal, pairwise_offset, pairwise_sq_dist

MASK = ("agents", "action_mask")  # where the env (shield=True) puts action_mask's output


@functools.cache
def link_moves(comm_d2: int, reach: int) -> torch.Tensor:
    """``S(delta)`` for every offset ``delta = (dx, dy)`` with ``|dx|, |dy| <= r``, ``r`` the
    smaller of ``isqrt(comm_d2)`` and ``reach`` (the longest offset on the grid):
    ``[2r+1, 2r+1, 5]`` bool, row ``r + dy``, column ``r + dx``, the moves in the order of
    eq. (6). A CPU tensor, made once per ``(comm_d2, reach)``.

    Of the sets of moves that contain hold and every move toward the other end, and keep the
    link for any pair ``s, s'`` from the set (``|delta - s - s'|^2 <= comm_d2``), the largest;
    ties go to the smallest worst-case length, then to the first in a fixed order. It is
    chosen for the offsets of one half-plane and negated for the other, so that the two ends of
    a link always get ``S(delta)`` and ``-S(delta)``. A link that no pair of moves can
    stretch beyond R allows every move; offsets longer than R (no link) allow only hold.
    """
    r = min(math.isqrt(comm_d2), reach)
    axis = torch.arange(-r, r + 1)
    dy, dx = torch.meshgrid(axis, axis, indexing="ij")
    d2 = dx * dx + dy * dy
    stretched = torch.maximum(torch.maximum((dx.abs() + 2) ** 2 + dy * dy,
                                            dx * dx + (dy.abs() + 2) ** 2),
                              (dx.abs() + 1) ** 2 + (dy.abs() + 1) ** 2)  # the worst pair
    moves = torch.tensor(MOVES)  # [5, 2], hold last
    table = (d2 <= comm_d2).unsqueeze(-1) | (moves.abs().sum(-1) == 0)
    # Search only the links some pair of moves could break, in one half-plane (dy > 0, or
    # dy = 0 and dx >= 0); the other half-plane's are the negated sets.
    half = (dy > 0) | ((dy == 0) & (dx >= 0))
    search = ((d2 <= comm_d2) & (stretched > comm_d2) & half).nonzero()  # [K, 2] (row, col)
    delta = torch.stack((dx, dy), -1)[search[:, 0], search[:, 1]].view(-1, 1, 1, 2)
    sets = torch.tensor([[bool(k >> m & 1) for m in range(4)] + [True] for k in range(16)])
    after = delta - moves.view(1, 5, 1, 2) - moves.view(1, 1, 5, 2)  # [K, 5, 5, 2]
    pair = sets.view(16, 5, 1) & sets.view(16, 1, 5)  # [16, 5, 5]
    worst = torch.where(pair, (after * after).sum(-1).unsqueeze(1), 0).amax((-1, -2))  # [K, 16]
    toward = (delta.view(-1, 1, 2) * moves[:4]).sum(-1) > 0  # [K, 4]
    feasible = (worst <= comm_d2) & (sets[:, :4] | ~toward.unsqueeze(1)).all(-1)
    key = sets.sum(-1) * (comm_d2 + 1) * 16 - worst * 16 - torch.arange(16)  # size, worst, index
    best = key.masked_fill(~feasible, torch.iinfo(key.dtype).min).argmax(-1)  # [K]
    table[search[:, 0], search[:, 1]] = sets[best]
    # -S(delta) at -delta: a point reflection of the offsets, and of the moves (north <-> south,
    # east <-> west)
    mirror = 2 * r - search
    table[mirror[:, 0], mirror[:, 1]] = sets[best][:, list(OPPOSITE)]
    return table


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
                alive: torch.Tensor | None = None, table: torch.Tensor | None = None
                ) -> torch.Tensor:
    """Allowed moves ``[B, N, 5]`` bool (the order of eq. 6); hold is always allowed, and
    the only move of a failed agent (``alive [B, N]`` False; None: all work). ``table``:
    :func:`link_moves` for these ``comm_d2`` and grid, made ahead (the env keeps it in its
    params, so a compiled step reads it rather than traces its making); None makes it here."""
    moves = torch.tensor(MOVES, device=position.device)  # [5, 2]
    target = position.unsqueeze(2) + moves  # [B, N, 5, 2]
    size = torch.tensor((width, height), device=position.device)
    inside = ((target >= 0) & (target < size)).all(-1)
    if table is None:
        table = link_moves(comm_d2, max(width, height) - 1)
    table = table.to(position.device)
    side = table.shape[0]
    # the table's row and column of each offset q_j - q_i (clamped where there is no link)
    cell = pairwise_offset(position).clamp(-(side // 2), side // 2) + side // 2
    flat = (cell[..., 1] * side + cell[..., 0]).flatten()  # [B * N * N]
    per_link = table.view(-1, 5).index_select(0, flat).view(*cell.shape[:-1], 5)  # S(q_j-q_i)
    keeps = (~rng_links(position, comm_d2, alive).unsqueeze(-1) | per_link).all(2)
    allowed = keeps & inside
    if alive is not None:
        allowed = torch.where(alive.unsqueeze(-1), allowed, (moves == 0).all(-1))
    return allowed
