"""Observations for learning, beyond the paper's flat own map: what an agent sees around
itself, a coarse picture of the whole domain, and where its linked team-mates are.

Each is a function of the agent's own map Z_i, its position and the positions of the agents
it is linked to (information it has over its links), so the policies stay decentralised.
Every shape is independent of N, so one network serves any team size.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from covrl.envs.grid import pairwise_offset

LOCAL_CHANNELS = ("z", "blocked", "mates")  # local_view channels
COARSE_CHANNELS = ("z", "self", "mates")  # coarse_view channels


def _window_offsets(radius: int, device) -> torch.Tensor:
    """``(dx, dy)`` of the ``(2r+1)^2`` window cells, row-major from ``dy = -r``: ``[K, 2]``."""
    r = torch.arange(-radius, radius + 1, device=device)
    dy, dx = torch.meshgrid(r, r, indexing="ij")
    return torch.stack((dx.flatten(), dy.flatten()), -1)


def local_view(position: torch.Tensor, z: torch.Tensor, adjacency: torch.Tensor,
               radius: int, free: torch.Tensor | None = None) -> torch.Tensor:
    """The ``(2r+1) x (2r+1)`` window centred on each agent, ``[B, N, 3, 2r+1, 2r+1]``:
    its own Z (0 outside D), 1 where no agent may stand (outside D, or an obstacle of
    ``free [H, W]``, the map every agent carries), and the number of linked team-mates on
    each cell. Row ``radius + dy``, column ``radius + dx`` is the cell ``q_i + (dx, dy)``.

    ``position [B, N, 2]``, ``z [B, N, H, W]``, ``adjacency [B, N, N]`` (links, no diagonal).
    """
    b, n, h, w = z.shape
    side = 2 * radius + 1
    cells = position.unsqueeze(2) + _window_offsets(radius, z.device)  # [B, N, K, 2]
    inside = ((cells >= 0) & (cells < torch.tensor((w, h), device=z.device))).all(-1)
    flat = (cells[..., 1].clamp(0, h - 1) * w + cells[..., 0].clamp(0, w - 1))
    seen = z.flatten(2).gather(2, flat) * inside  # [B, N, K]
    blocked = ~inside if free is None else ~(inside & free.flatten()[flat])

    delta = pairwise_offset(position)
    in_window = adjacency & (delta.abs() <= radius).all(-1)
    index = (delta[..., 1] + radius) * side + delta[..., 0] + radius
    mates = torch.zeros(b, n, side * side, device=z.device, dtype=z.dtype)
    mates.scatter_add_(2, index.clamp(0, side * side - 1), in_window.to(z.dtype))
    return torch.stack((seen, blocked.to(z.dtype), mates), 2).unflatten(-1, (side, side))


def coarse_view(position: torch.Tensor, z: torch.Tensor, adjacency: torch.Tensor,
                size: int) -> torch.Tensor:
    """The whole domain on a ``size x size`` grid of blocks, ``[B, N, 3, size, size]``: the
    mean of the own Z over each block (adaptive pooling, so any ``W x H`` maps to it), 1 on
    the agent's own block, and the number of linked team-mates in each block."""
    b, n, h, w = z.shape
    pooled = F.adaptive_avg_pool2d(z.reshape(b * n, 1, h, w), size).view(b, n, size, size)
    block = (position[..., 1] * size // h) * size + position[..., 0] * size // w  # [B, N]
    own = F.one_hot(block, size * size).to(z.dtype)
    mates = adjacency.to(z.dtype) @ own  # [B, N, size^2]: linked agents per block
    return torch.stack((pooled, own.view(b, n, size, size), mates.view(b, n, size, size)), 2)
