"""Cell geometry shared by the model and its options: moves, squared distances in cells."""

from __future__ import annotations

import math

import torch

MOVES = ((0, 1), (0, -1), (1, 0), (-1, 0), (0, 0))  # eq. (6): north, south, east, west, hold
OPPOSITE = tuple(MOVES.index((-dx, -dy)) for dx, dy in MOVES)  # the move that undoes each
NORTH, SOUTH, EAST, WEST, HOLD = range(len(MOVES))  # the action index of each move


def max_sq_cells(radius: float, cell_size: float) -> int:
    """Largest integer ``d2`` with ``cell_size * sqrt(d2) <= radius`` (-1 if none)."""
    r2 = radius * radius
    mu2 = cell_size * cell_size
    d2 = math.floor(r2 / mu2) + 1
    while d2 >= 0 and d2 * mu2 > r2:
        d2 -= 1
    return d2


def pairwise_offset(position: torch.Tensor) -> torch.Tensor:
    """``[B, N, 2]`` -> ``q_j - q_i`` in cells, ``[B, i, j, 2]``."""
    return position.unsqueeze(1) - position.unsqueeze(2)


def pairwise_sq_dist(position: torch.Tensor) -> torch.Tensor:
    """``[B, N, 2]`` -> squared distances in cells ``[B, N, N]``."""
    diff = pairwise_offset(position)
    return (diff * diff).sum(-1)


def off_diagonal(n: int, device) -> torch.Tensor:
    return ~torch.eye(n, dtype=torch.bool, device=device)
