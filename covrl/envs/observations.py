"""What the env reports about a state: the paper's observation, the global state a
centralised critic may read, and the optional outputs (shield mask, views, last move)."""

from __future__ import annotations

import torch

from covrl.envs import shield, views
from covrl.envs.graph import Graph, fiedler, graph, n_clusters
from covrl.envs.params import CoverageParams, free_cells
from covrl.envs.physics import CoverageState, alive, collision_flags, normalise
from covrl.envs.rewards import REWARD_TERMS


def observe(position: torch.Tensor, awareness: torch.Tensor, width: int, height: int):
    """Section III-B-2: own normalised position then own Z map of (7), ``[B, N, 2 + M]``;
    returns it and ``z [B, N, H, W]``, a view into it, so Z is written once."""
    scale = torch.tensor((width - 1, height - 1), device=position.device,
                         dtype=awareness.dtype)
    observation = torch.cat((position.to(awareness.dtype) / scale,
                             normalise(awareness).flatten(2)), dim=-1)
    return observation, observation[..., 2:].unflatten(-1, (height, width))


def global_state(observation: torch.Tensor, alive: torch.Tensor) -> torch.Tensor:
    """What a centralised critic may read and no agent knows, ``[B, 2N + M]``: every agent's
    normalised position (the head of its observation), then the team's map, each cell's
    largest Z (7) over the working agents (the freshest any of them holds; zeros once none
    works). ``observation [B, N, 2 + M]`` and ``alive [B, N]`` as :func:`outputs` gives them."""
    position, z = observation[..., :2], observation[..., 2:]
    team_map = z.where(alive.unsqueeze(-1), 0.0).amax(1)
    return torch.cat((position.flatten(1), team_map), dim=-1)


def outputs(state: CoverageState, g: Graph, p: CoverageParams) -> dict[str, torch.Tensor]:
    """What the env reports about a state, after a step or a reset: ``observation
    [B, N, 2+M]``, ``z [B, N, H, W]``, its sum ``z_sum`` and mean ``mean_z`` over the cells
    without obstacles ``[B, N]``, ``alive [B, N]``, ``lambda2 [B]``, ``connected [B]``,
    ``n_clusters [B]`` (the last three over the working agents), ``truncated [B]``, and where
    the options ask for them ``action_mask [B, N, 5]`` (:mod:`covrl.envs.shield`),
    ``local_view`` and ``coarse_view`` (:mod:`covrl.envs.views`). ``g`` is the graph on
    ``state.position`` (over the working agents)."""
    working = alive(state.failure_step, state.step)
    observation, z = observe(state.position, state.awareness, p.width, p.height)
    z_sum = (z * free_cells(p, z.device)).flatten(2).sum(-1)  # obstacles are no coverage
    out = {
        "observation": observation,
        "z": z,
        "z_sum": z_sum,
        "mean_z": z_sum / p.n_free,
        "alive": torch.ones_like(z_sum, dtype=torch.bool) if working is None else working,
        "lambda2": fiedler(g.adjacency, g.connected, working, p.lambda2_table),
        "connected": g.connected,
        "n_clusters": n_clusters(g.reach, working),
        "truncated": state.step >= p.max_steps,
    }
    if p.shield:
        out["action_mask"] = shield.action_mask(state.position, p.width, p.height, p.comm_d2,
                                                working, p.link_moves)
    if p.view_radius:
        out["local_view"] = views.local_view(state.position, z, g.adjacency, p.view_radius,
                                            free_cells(p, z.device))
    if p.coarse_size:
        out["coarse_view"] = views.coarse_view(state.position, z, g.adjacency, p.coarse_size)
    return out


def reset_outputs(state: CoverageState, p: CoverageParams) -> dict[str, torch.Tensor]:
    """:func:`outputs` of a fresh state, with its collision flags and zero reward terms."""
    zeros = torch.zeros(state.z_sum.shape, device=state.z_sum.device)
    working = alive(state.failure_step, state.step)
    return {**outputs(state, graph(state.position, p.comm_d2, working), p),
            "collided": collision_flags(state.position, p.collision_d2, working),
            **{k: zeros for k in REWARD_TERMS}}

