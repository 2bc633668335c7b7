"""The coverage model as pure tensor functions, one per equation of the paper.

Everything is batch first: ``B`` environments, ``N`` agents, maps ``[H, W]`` (row ``y``,
column ``x``), ``M = H * W`` cells. Positions are integer cells ``(x, y)``. Distances are
compared as squared numbers of cells against a precomputed integer threshold (see
:func:`max_sq_cells`), which is exact and avoids any float rounding at the disk's edge.
``docs/model.md`` explains every choice; ``../shared/spec/dynamics.md`` is the contract.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import torch

# Last-visit record of a cell nobody has sensed yet: <= k - h_T for every step k.
NEVER = -(2**30)
ACTION_NAMES = ("north", "south", "east", "west", "hold")  # the order of eq. (6)
REWARD_TERMS = ("awareness_gain", "exploration", "connectivity", "boundary", "collision")


def max_sq_cells(radius: float, cell_size: float) -> int:
    """Largest integer ``d2`` with ``cell_size * sqrt(d2) <= radius`` (-1 if none)."""
    r2 = radius * radius
    mu2 = cell_size * cell_size
    d2 = math.floor(r2 / mu2) + 1
    while d2 >= 0 and d2 * mu2 > r2:
        d2 -= 1
    return d2


@dataclass(frozen=True)
class CoverageParams:
    """Static parameters of one model instance (hashable, so ``torch.compile`` treats them
    as constants). Radii are stored as squared cell counts, see :func:`max_sq_cells`."""

    n_agents: int
    width: int
    height: int
    sense_d2: int
    comm_d2: int
    collision_d2: int
    alpha: float
    beta: float
    zeta0: float
    max_steps: int
    collision_resolution: bool
    consensus: str
    h_A: float
    h_E: float
    h_T: int
    h_C: float
    h_D: float
    h_B: float
    h_S: float


class CoverageState(NamedTuple):
    """The whole simulator state; nothing else is carried between steps.

    position: [B, N, 2] int64 ``(x, y)``; awareness: [B, N, H, W] float32, the raw zeta;
    last_visit: [B, N, H, W] int32, the record tau-bar of (4); z_sum: [B, N] float32, sum of
    Z over cells (what r_A of (8a) differences); step: [B] int64, the time index k.
    """

    position: torch.Tensor
    awareness: torch.Tensor
    last_visit: torch.Tensor
    z_sum: torch.Tensor
    step: torch.Tensor


def move(position: torch.Tensor, action: torch.Tensor, width: int, height: int):
    """Eqs. (5)-(6): ``[B, N, 2]``, ``[B, N]`` -> new position, out-of-bounds flag ``[B, N]``.

    A move that would leave D is not made; the agent stays and is flagged for (8d).
    """
    dx = (action == 2).long() - (action == 3).long()
    dy = (action == 0).long() - (action == 1).long()
    target = position + torch.stack((dx, dy), dim=-1)
    size = torch.tensor((width, height), device=position.device)
    inside = ((target >= 0) & (target < size)).all(-1)
    return torch.where(inside.unsqueeze(-1), target, position), ~inside


def pairwise_sq_dist(position: torch.Tensor) -> torch.Tensor:
    """``[B, N, 2]`` -> squared distances in cells ``[B, N, N]``."""
    diff = position.unsqueeze(2) - position.unsqueeze(1)
    return (diff * diff).sum(-1)


def off_diagonal(n: int, device) -> torch.Tensor:
    return ~torch.eye(n, dtype=torch.bool, device=device)


def collision_flags(position: torch.Tensor, collision_d2: int) -> torch.Tensor:
    """Flag of (8e): agent i is within the collision distance of some j != i. ``[B, N]``."""
    close = pairwise_sq_dist(position) <= collision_d2
    return (close & off_diagonal(position.shape[1], position.device)).any(-1)


def resolve_collisions(position: torch.Tensor, width: int, height: int) -> torch.Tensor:
    """Section III-B-1: one ordered pass; an agent on the cell of an earlier (already
    resolved) agent moves north-east if that is in D, else south-west, else stays."""
    resolved = [position[:, 0]]
    for i in range(1, position.shape[1]):
        here = position[:, i]
        clash = (torch.stack(resolved, 1) == here.unsqueeze(1)).all(-1).any(-1, keepdim=True)
        ne, sw = here + 1, here - 1
        ne_ok = ((ne[:, 0] < width) & (ne[:, 1] < height)).unsqueeze(-1)
        sw_ok = (sw >= 0).all(-1, keepdim=True)
        resolved.append(torch.where(clash & ne_ok, ne, torch.where(clash & sw_ok, sw, here)))
    return torch.stack(resolved, 1)


def comm_graph(position: torch.Tensor, comm_d2: int) -> torch.Tensor:
    """Adjacency A of section II-A: ``a_ij = 1`` iff ``i != j`` and within R. ``[B, N, N]``."""
    near = pairwise_sq_dist(position) <= comm_d2
    return near & off_diagonal(position.shape[1], position.device)


def reachability(adjacency: torch.Tensor) -> torch.Tensor:
    """Transitive closure of ``A + I`` by ceil(log2(N-1)) boolean squarings. ``[B, N, N]``."""
    n = adjacency.shape[-1]
    reach = (adjacency | ~off_diagonal(n, adjacency.device)).float()
    for _ in range(math.ceil(math.log2(n - 1)) if n > 2 else 0):
        reach = (reach @ reach).clamp_max(1.0)
    return reach > 0


def n_clusters(reach: torch.Tensor) -> torch.Tensor:
    """Number of connected components ``[B]``: agents that reach no lower-indexed agent."""
    n = reach.shape[-1]
    lower = torch.ones(n, n, dtype=torch.bool, device=reach.device).tril(-1)
    return (~(reach & lower).any(-1)).sum(-1)


def fiedler(adjacency: torch.Tensor, connected: torch.Tensor) -> torch.Tensor:
    """lambda_2 of ``L = Delta - A`` ``[B]``; exactly 0 where the graph is disconnected, so
    that connected <=> lambda_2 > 0 holds without an eigenvalue tolerance."""
    n = adjacency.shape[-1]
    if n == 1:
        return torch.zeros(adjacency.shape[0], device=adjacency.device)
    a = adjacency.float()
    laplacian = torch.diag_embed(a.sum(-1)) - a
    lambda2 = torch.linalg.eigvalsh(laplacian)[:, 1]
    return torch.where(connected, lambda2, torch.zeros_like(lambda2))


def sense(position: torch.Tensor, width: int, height: int, sense_d2: int) -> torch.Tensor:
    """Sensing disks of (2) as a mask ``[B, N, H, W]``; s_il = beta where True.

    Works on flat cells with float coordinates: a fused kernel then runs one vector loop
    over all ``M`` cells instead of a masked tail on every row. Exact for ``M < 2**22``,
    where ``floor((l + 1/2) / W)`` cannot round across an integer.
    """
    cell = torch.arange(width * height, device=position.device, dtype=torch.float32)
    y = ((cell + 0.5) * (1.0 / width)).floor()
    x = cell - y * width
    pos = position.float()
    dx = x - pos[..., 0, None]  # [B, N, M]
    dy = y - pos[..., 1, None]
    return (dx * dx + dy * dy <= sense_d2).unflatten(-1, (height, width))


def _links(neighbourhood: torch.Tensor, extra: int):
    """``(offset, linked)`` for each cyclic agent offset: ``linked[b, i]`` says whether agent
    ``(i + offset) % N`` is in N_i, shaped ``[B, N, 1, ...]`` (``extra`` ones) to broadcast.

    Walking the offsets pairs every agent with one other at once, so the neighbourhood ops
    below are ``[B, N, ...]`` ops and no ``[B, N, N, ...]`` intermediate exists; ``roll``
    is pure index arithmetic, which ``torch.compile`` fuses into one loop over the cells.
    """
    n = neighbourhood.shape[-1]
    for offset in range(1, n):
        linked = neighbourhood.roll(-offset, -1).diagonal(dim1=-2, dim2=-1)
        yield offset, linked.reshape(*linked.shape, *(1,) * extra)


def neighbourhood_max(values: torch.Tensor, neighbourhood: torch.Tensor) -> torch.Tensor:
    """``max_{j in N_i} values_j`` for ``values [B, N, ...]`` and a neighbourhood that holds
    the diagonal ``[B, N, N]``."""
    out = values
    for offset, linked in _links(neighbourhood, values.dim() - 2):
        out = torch.where(linked, torch.maximum(out, values.roll(-offset, 1)), out)
    return out


def sensing_count(sensed: torch.Tensor, neighbourhood: torch.Tensor) -> torch.Tensor:
    """Number of agents of each closed neighbourhood sensing each cell ``[B, N, H, W]``."""
    count = sensed.float()
    for offset, linked in _links(neighbourhood, sensed.dim() - 2):
        count = count + (linked & sensed.roll(-offset, 1)).float()
    return count


def update_awareness(awareness, count, neighbourhood, alpha: float, beta: float):
    """Eq. (1): ``(1 - alpha) max_{j in N_i} zeta_j + sum_{j in N_i} s_j``.

    Floored at float32's smallest normal number so that ``zeta > 0`` of (3) survives
    underflow over long episodes.
    """
    decayed = (1.0 - alpha) * neighbourhood_max(awareness, neighbourhood)
    tiny = torch.finfo(awareness.dtype).tiny
    return (decayed + beta * count).clamp_min(tiny)


def update_last_visit(last_visit, count, neighbourhood, step):
    """Eq. (4): ``k`` where some j in N_i senses the cell now, else the neighbourhood's
    latest record. ``step``: [B], the new time index k."""
    now = step.to(last_visit.dtype).view(-1, 1, 1, 1)
    return torch.where(count > 0, now, neighbourhood_max(last_visit, neighbourhood))


def _tenth_root_coefficients(degree: int = 7) -> tuple[float, ...]:
    """Monomial coefficients, lowest first, of the Chebyshev interpolant of
    ``(1 + t)^(-1/10)`` on ``0 <= t <= 1``; degree 7 is within 1e-7 relative, below float32's
    epsilon, and a polynomial fuses into a few multiply-adds where ``pow`` is a costly call."""
    fit = np.polynomial.Chebyshev.interpolate(lambda t: (1.0 + t) ** -0.1, degree, domain=(0, 1))
    return tuple(float(c) for c in fit.convert(kind=np.polynomial.Polynomial).coef)


TENTH_ROOT = _tenth_root_coefficients()


def normalise(awareness: torch.Tensor) -> torch.Tensor:
    """Eq. (7): ``Z = zeta / (1 + zeta^10)^(1/10)``, overflow-free for any zeta > 0.

    Above 1 it equals ``(1 + zeta^-10)^(-1/10)``, so ``Z = min(zeta, 1) (1 + t)^(-1/10)``
    with ``t = min(zeta, 1/zeta)^10`` in [0, 1] on both sides: nothing overflows, and
    :data:`TENTH_ROOT` approximates the root there.
    """
    # Below r = 0.2 the root rounds to 1 anyway; the floor keeps t a normal float, since
    # subnormal arithmetic is ~30x slower on x86 and long episodes decay zeta that far.
    r2 = torch.minimum(awareness, awareness.reciprocal()).clamp_min(1e-3).square()
    t = r2.square().square() * r2
    root = TENTH_ROOT[-1]
    for c in reversed(TENTH_ROOT[:-1]):
        root = root * t + c
    return awareness.clamp_max(1.0) * root


def exploration_flags(sensed, last_visit_before, step, h_T: int):
    """e_il of (8b): agent i senses a cell whose record (before this step) is <= k - h_T."""
    stale = last_visit_before <= (step - h_T).to(last_visit_before.dtype).view(-1, 1, 1, 1)
    return sensed & stale


def reward_terms(p: CoverageParams, z_sum, z_sum_before, explore, connected, out_of_bounds,
                 collided) -> dict[str, torch.Tensor]:
    """Eqs. (8a)-(8e), each ``[B, N]``; (8f) is their sum."""
    connectivity = torch.where(connected, p.h_C, -p.h_D).unsqueeze(-1)
    return {
        "awareness_gain": p.h_A * (z_sum - z_sum_before),
        "exploration": p.h_E * explore.flatten(2).sum(-1, dtype=torch.float32),
        "connectivity": connectivity.expand_as(z_sum),
        "boundary": -p.h_B * out_of_bounds.float(),
        "collision": -p.h_S * collided.float(),
    }


def observe(position: torch.Tensor, z: torch.Tensor, width: int, height: int):
    """Section III-B-2: own normalised position then own Z map. ``[B, N, 2 + M]``."""
    scale = torch.tensor((width - 1, height - 1), device=position.device, dtype=z.dtype)
    return torch.cat((position.to(z.dtype) / scale, z.flatten(2)), dim=-1)


def initial_state(position: torch.Tensor, p: CoverageParams) -> CoverageState:
    """The state at k = 0 for given positions ``[B, N, 2]``."""
    b = position.shape[0]
    shape = (b, p.n_agents, p.height, p.width)
    awareness = torch.full(shape, p.zeta0, device=position.device)
    z_sum = normalise(awareness).flatten(2).sum(-1)
    return CoverageState(
        position=position,
        awareness=awareness,
        last_visit=torch.full(shape, NEVER, dtype=torch.int32, device=position.device),
        z_sum=z_sum,
        step=torch.zeros(b, dtype=torch.long, device=position.device),
    )


def step(state: CoverageState, action: torch.Tensor, p: CoverageParams):
    """Algorithm 1, one step k-1 -> k for every env at once.

    Returns the new state and a dict of outputs: ``observation [B, N, 2+M]``, ``z [B, N, H,
    W]``, the reward terms ``[B, N]``, ``reward [B, N]``, ``lambda2 [B]``, ``connected [B]``,
    ``n_clusters [B]``, ``collided [B, N]``, ``truncated [B]``.
    """
    k = state.step + 1
    position, out_of_bounds = move(state.position, action, p.width, p.height)
    collided = collision_flags(position, p.collision_d2)
    if p.collision_resolution:
        position = resolve_collisions(position, p.width, p.height)

    adjacency = comm_graph(position, p.comm_d2)
    reach = reachability(adjacency)
    connected = reach.flatten(1).all(-1)
    if p.consensus == "component":
        neighbourhood = reach
    else:
        neighbourhood = adjacency | ~off_diagonal(p.n_agents, position.device)

    sensed = sense(position, p.width, p.height, p.sense_d2)
    count = sensing_count(sensed, neighbourhood)
    awareness = update_awareness(state.awareness, count, neighbourhood, p.alpha, p.beta)
    last_visit = update_last_visit(state.last_visit, count, neighbourhood, k)
    explore = exploration_flags(sensed, state.last_visit, k, p.h_T)

    observation = observe(position, normalise(awareness), p.width, p.height)
    z = observation[..., 2:].unflatten(-1, (p.height, p.width))  # a view: Z is written once
    z_sum = z.flatten(2).sum(-1)
    terms = reward_terms(p, z_sum, state.z_sum, explore, connected, out_of_bounds, collided)
    outputs = {
        "observation": observation,
        "z": z,
        "reward": sum(terms.values()),
        "lambda2": fiedler(adjacency, connected),
        "connected": connected,
        "n_clusters": n_clusters(reach),
        "collided": collided,
        "truncated": k >= p.max_steps,
        **terms,
    }
    return CoverageState(position, awareness, last_visit, z_sum, k), outputs


def compiled_step(**kwargs):
    """:func:`step` through ``torch.compile`` (``kwargs`` go to it), by default with static
    shapes: one graph per (B, N, H, W), its cell-wise work fused into a few loops over the
    cells (``docs/performance.md``)."""
    return torch.compile(step, **{"dynamic": False, **kwargs})


def initial_positions(b: int, p: CoverageParams, init: str, generator: torch.Generator,
                      device) -> torch.Tensor:
    """Distinct random cells ``[B, N, 2]``; with ``init="connected"`` each agent is drawn
    among the free cells within R of an agent already placed, so the graph is connected."""
    m = p.width * p.height
    cells = torch.arange(m, device=device)
    cell_x, cell_y = cells % p.width, cells // p.width
    free = torch.ones(b, m, dtype=torch.bool, device=device)
    near = torch.ones(b, m, dtype=torch.bool, device=device)
    chosen = []
    for i in range(p.n_agents):
        allowed = free & near if init == "connected" else free
        score = torch.rand(b, m, generator=generator, device=device)
        cell = score.masked_fill(~allowed, -1.0).argmax(-1)
        chosen.append(cell)
        free[torch.arange(b, device=device), cell] = False
        if init == "connected":
            dx = cell_x - (cell % p.width).unsqueeze(-1)
            dy = cell_y - (cell // p.width).unsqueeze(-1)
            reach_i = dx * dx + dy * dy <= p.comm_d2
            near = reach_i if i == 0 else near | reach_i
    cell = torch.stack(chosen, 1)
    return torch.stack((cell % p.width, cell // p.width), -1)
