"""Algorithm 1's step, composed from the physics, the graph, the observations and the
reward terms; :func:`compiled_step` is the same through ``torch.compile``."""

from __future__ import annotations

import torch

from covrl.envs.graph import graph
from covrl.envs.grid import HOLD, off_diagonal
from covrl.envs.observations import outputs
from covrl.envs.params import CoverageParams, free_cells
from covrl.envs.physics import (
    CoverageState,
    alive,
    collision_flags,
    explored_cells,
    links,
    move,
    resolve_collisions,
    sensing_gain,
    update_awareness,
    update_last_visit,
)
from covrl.envs.rewards import Signals, reward_terms


def step(state: CoverageState, action: torch.Tensor, p: CoverageParams):
    """Algorithm 1, one step k-1 -> k for every env at once.

    Returns the new state and a dict of outputs: those of :func:`outputs`, the reward terms
    ``[B, N]``, ``reward [B, N]`` and ``collided [B, N]``.
    """
    k = state.step + 1
    working = alive(state.failure_step, k)  # a failed agent holds, and is out of the graph
    free = free_cells(p, state.position.device)
    if working is not None:
        action = torch.where(working, action, HOLD)
    position, out_of_bounds = move(state.position, action, free)
    collided = collision_flags(position, p.collision_d2, working)
    if p.collision_resolution:
        position = resolve_collisions(position, free, working)

    g = graph(position, p.comm_d2, working)
    if p.consensus == "component":
        neighbourhood = g.reach
    else:
        neighbourhood = g.adjacency | ~off_diagonal(p.n_agents, position.device)

    linked = links(neighbourhood)  # each agent's list of links: the ops below read them
    gain = sensing_gain(position, linked, p.width, p.height, p.sense_d2, p.betas, working)
    # a failed agent has only itself as neighbour and senses nothing: with no decay its
    # maps (awareness and last-visit record) stay as they were
    decay = p.decay if working is None else \
        torch.as_tensor(p.decay, device=position.device) * working[..., None, None]
    awareness = update_awareness(state.awareness, gain, linked, decay)
    last_visit = update_last_visit(state.last_visit, gain, linked, k)

    new = CoverageState(position, awareness, last_visit, state.z_sum, k, state.failure_step)
    out = outputs(new, g, p)
    z_sum = out["z_sum"]
    zeros = torch.zeros_like(z_sum)
    if p.reward == "awareness":  # the level of Z in place of (8a), (8b)
        gain, explored, level = zeros, zeros, out["mean_z"]
    else:
        gain = z_sum - state.z_sum
        explored = explored_cells(position, state.last_visit, k, p.h_T, free, p.sense_d2,
                                  working)
        level = zeros
    terms = reward_terms(p, Signals(gain, explored, level, g.connected, out_of_bounds,
                                    collided, position, working))
    out.update(reward=sum(terms.values()), collided=collided, **terms)
    return new._replace(z_sum=z_sum), out


def compiled_step(**kwargs):
    """:func:`step` through ``torch.compile`` (``kwargs`` go to it), by default with static
    shapes: one graph per (B, N, H, W), its cell-wise work fused into a few loops over the
    cells (``docs/performance.md``)."""
    return torch.compile(step, **{"dynamic": False, **kwargs})

