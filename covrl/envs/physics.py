"""Algorithm 1's physics as pure tensor functions: the state, failures, moves (5)-(6),
collisions, sensing (2), awareness (1) and its normalisation (7), the last-visit record (4)."""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
import torch

from covrl.envs.graph import comm_graph
from covrl.envs.grid import MOVES
from covrl.envs.params import NEVER, CoverageParams, free_cells


class CoverageState(NamedTuple):
    """The whole simulator state; nothing else is carried between steps.

    position: [B, N, 2] int64 ``(x, y)``; awareness: [B, N, H, W] float32, the raw zeta;
    last_visit: [B, N, H, W] float32, the record tau-bar of (4), a whole step index (exact
    below :data:`EXACT_STEPS`); z_sum: [B, N] float32, sum of
    Z over cells (what r_A of (8a) differences); step: [B] int64, the time index k;
    failure_step: [B, N] int64, the step at which each agent fails (-1: never; see
    :func:`alive`), or None where no agent can fail: the step then does none of the work
    failures need (the paper's step, as fast as before).
    """

    position: torch.Tensor
    awareness: torch.Tensor
    last_visit: torch.Tensor
    z_sum: torch.Tensor
    step: torch.Tensor
    failure_step: torch.Tensor | None


NEVER_FAILS = -1
# Up to this many agents a compiled step reads every other agent's maps (N - 1 columns of the
# lists, static shapes), which inductor fuses into its loop over the cells, and unrolls the
# collision pass; for more, the link-dependent work and the collision pass run outside the
# compiled graph (:func:`over_links`), over the links that exist, while inductor still fuses
# the step's cell-wise rest around them. Compiled at B = 64 (one thread, two training jobs
# running): N = 16 on 30 x 30 took 40.9 ms a step with all columns and 48.0 over the links,
# N = 32 on 64 x 64 624 and 524 ms.
FUSED_MAX_AGENTS = 16


def alive(failure_step: torch.Tensor | None, step: torch.Tensor) -> torch.Tensor | None:
    """Which agents work at time index ``k`` (``step [B]``): ``[B, N]`` bool (None: all, no
    failure scheduled). An agent with ``failure_step = s >= 0`` makes steps 1 .. s-1 and
    fails at step s: from then on it holds, senses nothing, has no links and its maps stay
    as they were (docs/model.md)."""
    if failure_step is None:
        return None
    return (failure_step < 0) | (step.unsqueeze(-1) < failure_step)


def failure_steps(b: int, p: CoverageParams, generator: torch.Generator,
                  device) -> torch.Tensor | None:
    """Failure steps ``[B, N]`` for ``failure_prob``: a failure with probability p at each
    step, independently, is a geometric first failure step ``T >= 1``, drawn here once per
    episode so that the step stays a pure function (None where p = 0: no failures)."""
    if p.failure_prob == 0:
        return None
    if p.failure_prob == 1:
        return torch.ones((b, p.n_agents), dtype=torch.long, device=device)
    u = torch.rand(b, p.n_agents, generator=generator, device=device, dtype=torch.float64)
    first = torch.floor(torch.log1p(-u) / math.log1p(-p.failure_prob)) + 1
    return first.clamp_max(2**62).long()


def move(position: torch.Tensor, action: torch.Tensor, free: torch.Tensor):
    """Eqs. (5)-(6): ``[B, N, 2]``, ``[B, N]`` -> new position, out-of-bounds flag ``[B, N]``.

    A move that would leave D, or enter a cell blocked by an obstacle (``free [H, W]``
    False), is not made; the agent stays and is flagged for (8d).
    """
    target = position + torch.tensor(MOVES, device=position.device)[action]
    height, width = free.shape
    size = torch.tensor((width, height), device=position.device)
    inside = ((target >= 0) & (target < size)).all(-1)
    x, y = target[..., 0].clamp(0, width - 1), target[..., 1].clamp(0, height - 1)
    allowed = inside & free[y, x]
    return torch.where(allowed.unsqueeze(-1), target, position), ~allowed


def collision_flags(position: torch.Tensor, collision_d2: int,
                    alive: torch.Tensor | None = None) -> torch.Tensor:
    """Flag of (8e): agent i is within the collision distance of some j != i. ``[B, N]``.
    A failed agent (``alive [B, N]`` False) has left the mission: it collides with nobody.
    The pairs are those of :func:`comm_graph` at the collision distance."""
    return comm_graph(position, collision_d2, alive).any(-1)


def resolve_collisions(position: torch.Tensor, free: torch.Tensor,
                       alive: torch.Tensor | None = None) -> torch.Tensor:
    """Section III-B-1: one ordered pass; an agent on the cell of an earlier (already
    resolved) agent moves north-east if that is a free cell of D, else south-west, else
    stays. ``free [H, W]``: cells without obstacles; failed agents (``alive [B, N]`` False)
    take no part. Eager, the pass starts at the first agent on an earlier agent's cell (in any
    env; the ones before it stay where they are), and is skipped where none is. A pass of N
    agents would unroll into a graph of N^2 ops when compiled: for more than
    :data:`FUSED_MAX_AGENTS` agents it runs outside the compiled graph."""
    n = position.shape[1]
    if torch.compiler.is_compiling() and n > FUSED_MAX_AGENTS:
        return resolve_collisions_eagerly(position, free, alive)
    start = 1
    if not torch.compiler.is_compiling():
        agent = torch.arange(n, device=position.device)
        shared = (position.unsqueeze(2) == position.unsqueeze(1)).all(-1) & \
            (agent.view(-1, 1) > agent)  # [B, i, j]: i on the cell of an earlier j
        if alive is not None:
            shared &= alive.unsqueeze(2) & alive.unsqueeze(1)
        clashing = shared.any(-1).any(0).nonzero()
        if not len(clashing):
            return position
        start = int(clashing[0])
    height, width = free.shape
    # where each agent goes if it clashes: its own cell is not moved before its turn
    ne, sw = position + 1, position - 1
    ne_ok = (ne[..., 0] < width) & (ne[..., 1] < height) & \
        free[ne[..., 1].clamp_max(height - 1), ne[..., 0].clamp_max(width - 1)]
    sw_ok = (sw >= 0).all(-1) & free[sw[..., 1].clamp_min(0), sw[..., 0].clamp_min(0)]
    moved = torch.where(ne_ok.unsqueeze(-1), ne, torch.where(sw_ok.unsqueeze(-1), sw, position))
    resolved = position.clone()
    for i in range(start, n):
        same = (resolved[:, :i] == position[:, i:i + 1]).all(-1)  # [B, i]
        if alive is not None:
            same &= alive[:, :i] & alive[:, i:i + 1]
        resolved[:, i] = torch.where(same.any(-1, keepdim=True), moved[:, i], position[:, i])
    return resolved


resolve_collisions_eagerly = torch.compiler.disable(resolve_collisions)


def sense(position: torch.Tensor, width: int, height: int, sense_d2,
          alive: torch.Tensor | None = None) -> torch.Tensor:
    """Sensing disks of (2) as a mask ``[B, N, H, W]``; s_il = beta_i where True.
    ``sense_d2``: each agent's squared radius in cells, ``N`` ints; a failed agent
    (``alive [B, N]`` False) senses nothing.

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
    radius2 = torch.tensor(sense_d2, device=position.device, dtype=torch.float32)
    disk = dx * dx + dy * dy <= radius2.view(-1, 1)
    if alive is not None:
        disk = disk & alive.unsqueeze(-1)
    return disk.unflatten(-1, (height, width))


class Links(NamedTuple):
    """Each agent's neighbours but itself, as lists: ``index [B, N, D]`` names agents and
    ``valid [B, N, D]`` says which entries are links; the others pad a shorter list, and
    name the agent itself."""

    index: torch.Tensor
    valid: torch.Tensor


def links(neighbourhood: torch.Tensor) -> Links:
    """The lists of a neighbourhood ``[B, N, N]``: agent i's links first, in the cyclic
    order i + 1, i + 2, ... (mod N), so that sums over them add in one fixed order.

    The neighbourhood ops below walk the lists' D columns, each a ``[B, N, ...]`` gather, so
    no ``[B, N, N, H, W]`` intermediate is built and they cost ``B * N * (D + 1)`` map
    reads, not ``B * N * N``: a swarm's agent has a few links whatever N is. D is the
    largest degree in the batch; under ``torch.compile``, whose shapes are static, N - 1."""
    b, n = neighbourhood.shape[:2]
    me = torch.arange(n, device=neighbourhood.device).unsqueeze(-1)
    cyclic = ((me + torch.arange(1, n, device=neighbourhood.device)) % n).expand(b, n, n - 1)
    linked = neighbourhood.gather(-1, cyclic)  # [B, N, N - 1]: i + 1, i + 2, ... linked?
    degree = n - 1 if torch.compiler.is_compiling() or not linked.numel() else \
        int(linked.sum(-1).max())
    first = torch.sort((~linked).to(torch.uint8), stable=True, dim=-1).indices[..., :degree]
    valid = linked.gather(-1, first)
    return Links(torch.where(valid, cyclic.gather(-1, first), me), valid)


def linked_columns(links: Links) -> Links:
    """``links`` without the columns past the largest degree, which name no link (a compiled
    step's lists have N - 1 columns whatever the degrees)."""
    degree = int(links.valid.sum(-1).max()) if links.valid.numel() else 0
    return Links(links.index[..., :degree], links.valid[..., :degree])


def _each_link(links: Links, extra: int):
    """``(rows, agent, valid)`` for each column d of the lists: ``values[rows, agent]`` is
    each agent's d-th neighbour's ``[B, N, ...]`` slice (its own where the list is padded),
    ``valid`` shaped ``[B, N, 1, ...]`` (``extra`` ones) to broadcast over it."""
    b, n, degree = links.index.shape
    rows = torch.arange(b, device=links.index.device).unsqueeze(-1)
    for d in range(degree):
        yield rows, links.index[..., d], links.valid[..., d].reshape(b, n, *(1,) * extra)


CELL_BLOCK = 2048  # cells a block of :func:`max_over_links`: its buffers stay in cache
SMALL_MAPS = 2**18  # values below which :func:`max_over_links` does not sort (B = 10, N = 4)


def over_links(links: Links) -> bool:
    """Whether the link-dependent ops walk the lists' links that exist (eager, or a compiled
    step of more than :data:`FUSED_MAX_AGENTS` agents) rather than all their columns."""
    return not torch.compiler.is_compiling() or links.index.shape[1] > FUSED_MAX_AGENTS


def neighbourhood_max(values: torch.Tensor, links: Links) -> torch.Tensor:
    """``max_{j in N_i} values_j`` for ``values [B, N, ...]``, N_i being ``i`` and its
    ``links`` (:func:`links`; a padded entry names ``i``, which changes no maximum).

    Compiled for a small team, the maximum over every column, which inductor fuses into
    the step's loop over the cells; else :func:`max_over_links`."""
    if over_links(links):
        return max_over_links(values, links)
    out = values
    for rows, agent, _ in _each_link(links, values.dim() - 2):
        out = torch.maximum(out, values[rows, agent])
    return out


@torch.compiler.disable
def max_over_links(values: torch.Tensor, links: Links) -> torch.Tensor:
    """:func:`neighbourhood_max` over the links that exist, ``B * N * (mean degree + 1)``
    map reads. A block of :data:`CELL_BLOCK` cells at a time (its buffers then stay in
    cache), the agents' maps are copied into a buffer sorted by degree, so that the agents
    with a d-th link are a prefix of it: each column is then one ``index_select`` of that
    prefix's neighbours' maps and one in-place maximum. At B = 4, N = 64, 128 x 128 (mean
    degree 6.4, largest 16) it takes a third of the time of the 16 columns over every agent's
    whole maps (``docs/performance.md``). Maps of :data:`SMALL_MAPS` values or fewer in all
    skip the sorting, whose own few operations cost more there than the padded entries:
    each column is one ``index_select`` of every agent's d-th neighbour's map."""
    links = linked_columns(links)
    b, n, width = links.index.shape
    flat = values.reshape(b * n, -1)
    base = torch.arange(b, device=values.device).repeat_interleave(n) * n
    if flat.numel() <= SMALL_MAPS:
        index = base.unsqueeze(-1) + links.index.reshape(b * n, width)
        out, column = flat.clone(), torch.empty_like(flat)
        for d in range(width):
            torch.index_select(flat, 0, index[:, d], out=column)
            torch.maximum(out, column, out=out)
        return out.view(values.shape)
    degree = links.valid.reshape(b * n, width).sum(-1)
    order = torch.sort(degree, descending=True, stable=True).indices
    back = torch.argsort(order)
    index = (base.unsqueeze(-1) + links.index.reshape(b * n, width))[order]  # rows of flat
    counts = (degree.unsqueeze(-1) > torch.arange(width, device=values.device)).sum(0)
    counts = counts.tolist()  # column d's links are in the first counts[d] sorted rows
    out = torch.empty_like(flat)
    sorted_block = flat.new_empty((b * n, min(CELL_BLOCK, flat.shape[1])))
    column = flat.new_empty((counts[0] if counts else 0, sorted_block.shape[1]))
    for start in range(0, flat.shape[1], CELL_BLOCK):
        block = flat[:, start:start + CELL_BLOCK]
        mine = sorted_block[:, :block.shape[1]]
        torch.index_select(block, 0, order, out=mine)
        for d, k in enumerate(counts):
            gathered = column[:k, :block.shape[1]]
            torch.index_select(block, 0, index[:k, d], out=gathered)
            torch.maximum(mine[:k], gathered, out=mine[:k])
        out[:, start:start + CELL_BLOCK] = mine.index_select(0, back)
    return out.view(values.shape)


@functools.cache
def _disk(sense_d2) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(dx, dy, d2)``: every cell offset within the largest of the squared radii, ``[K]``
    ints each (K is about pi sigma^2)."""
    r = math.isqrt(max(sense_d2))
    dy, dx = torch.meshgrid(torch.arange(-r, r + 1), torch.arange(-r, r + 1), indexing="ij")
    d2 = dx * dx + dy * dy
    keep = d2 <= max(sense_d2)
    return dx[keep], dy[keep], d2[keep]


def disk_cells(position: torch.Tensor, width: int, height: int, sense_d2,
               alive: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """The disks of :func:`sense` as cell lists: ``cell [B, N, K]``, flat indices ``y W + x``
    into a map, and ``inside [B, N, K]``, which entries are cells of the agent's disk (in D,
    within its own radius, the agent working); the others name a cell clamped into D."""
    device = position.device
    dx, dy, d2 = (t.to(device) for t in _disk(sense_d2))
    x, y = position[..., :1] + dx, position[..., 1:] + dy  # [B, N, K]: each agent's disk
    inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
    inside = inside & (d2 <= torch.tensor(sense_d2, device=device).unsqueeze(-1))
    if alive is not None:
        inside = inside & alive.unsqueeze(-1)
    return y.clamp(0, height - 1) * width + x.clamp(0, width - 1), inside


def sensing_gain(position: torch.Tensor, links: Links, width: int, height: int, sense_d2,
                 betas, alive: torch.Tensor | None = None) -> torch.Tensor:
    """The sum of (1): ``sum_{j in N_i} s_jl`` with ``s_jl = beta_j`` where j senses cell l
    (the disks of :func:`sense`: ``sense_d2``, N ints), ``[B, N, H, W]``, N_i being ``i`` and
    its ``links``; ``betas``: N floats; a failed agent (``alive [B, N]`` False) adds nothing.

    Eager on the CPU, over the disks' cells (:func:`gain_over_disks`); compiled, and on an
    accelerator, over the maps (:func:`gain_over_maps`), which inductor fuses into the step's
    loop over the cells, where the disks' scattered adds made a compiled step 3-4 times
    slower (B = 1024, N = 4). Both add i's disk, then its links' in the order of the lists."""
    if over_links(links) and position.device.type == "cpu":
        return gain_over_disks(position, links, width, height, sense_d2, betas, alive)
    return gain_over_maps(sense(position, width, height, sense_d2, alive), links, betas)


def gain_over_maps(sensed: torch.Tensor, links: Links, betas) -> torch.Tensor:
    """:func:`sensing_gain` from the disks as maps ``sensed [B, N, H, W]``: a pass over the
    map per column of the lists."""
    strength = torch.tensor(betas, device=sensed.device, dtype=torch.float32).view(-1, 1, 1)
    gain = torch.where(sensed, strength, 0.0)
    for rows, agent, valid in _each_link(links, sensed.dim() - 2):
        gain = gain + torch.where(valid & sensed[rows, agent], strength[agent], 0.0)
    return gain


@torch.compiler.disable
def gain_over_disks(position: torch.Tensor, links: Links, width: int, height: int, sense_d2,
                    betas, alive: torch.Tensor | None = None) -> torch.Tensor:
    """:func:`sensing_gain` over the disks' cells only: each agent's map receives the cells
    of its own disk, then of each column's neighbour's (``index_add_``; a disk covers a cell
    once, so each column adds at most once to a cell), costing ``B * N * (D + 1) * K``
    for K ~ pi sigma^2 cells a disk, not a pass over the map per column."""
    b, n = position.shape[:2]
    device = position.device
    links = linked_columns(links)
    cell, inside = disk_cells(position, width, height, sense_d2, alive)
    strength = torch.tensor(betas, device=device, dtype=torch.float32).unsqueeze(-1)
    weight = torch.where(inside, strength, 0.0)  # [B, N, K]: s_jl on j's disk
    rows = torch.arange(b, device=device).unsqueeze(-1)
    base = (rows * n + torch.arange(n, device=device)).unsqueeze(-1) * (width * height)
    gain = torch.zeros(b * n * width * height, device=device, dtype=weight.dtype)
    gain.index_add_(0, (base + cell).flatten(), weight.flatten())  # i's own disk
    for rows, agent, valid in _each_link(links, 1):
        gain.index_add_(0, (base + cell[rows, agent]).flatten(),
                        (weight[rows, agent] * valid).flatten())
    return gain.view(b, n, height, width)


def update_awareness(awareness, gain, links: Links, alpha):
    """Eq. (1): ``(1 - alpha) max_{j in N_i} zeta_j + sum_{j in N_i} s_j`` (``gain``, from
    :func:`sensing_gain`); ``alpha`` a number or a tensor that broadcasts to the maps (one
    per cell ``[H, W]``; 0 for a failed agent, whose map then stays as it is).

    Floored at float32's smallest normal number so that ``zeta > 0`` of (3) survives
    underflow over long episodes; the decay's input is floored too, so that no product is a
    subnormal number (a microcode assist per value on x86, which would slow every step of an
    episode longer than ~800 steps several times over).
    """
    tiny = torch.finfo(awareness.dtype).tiny
    keep = 1.0 - torch.as_tensor(alpha, dtype=awareness.dtype, device=awareness.device)
    latest = neighbourhood_max(awareness, links).clamp_min(tiny / keep)
    return latest.mul_(keep).add_(gain).clamp_min_(tiny)  # in place: see normalise


def update_last_visit(last_visit, gain, links: Links, step):
    """Eq. (4): ``k`` where some j in N_i senses the cell now (``gain > 0``: every beta_j is
    positive), else the neighbourhood's latest record. ``step``: [B], the new time index k."""
    now = step.to(last_visit.dtype).view(-1, 1, 1, 1)
    return torch.where(gain > 0, now, neighbourhood_max(last_visit, links))


def _tenth_root_coefficients(degree: int = 7) -> tuple[float, ...]:
    """Monomial coefficients, lowest first, of the Chebyshev interpolant of
    ``(1 + t)^(-1/10)`` on ``0 <= t <= 1``; degree 7 is within 1e-7 relative, below float32's
    epsilon, and a polynomial fuses into a few multiply-adds where ``pow`` is a costly call."""
    fit = np.polynomial.Chebyshev.interpolate(lambda t: (1.0 + t) ** -0.1, degree, domain=(0, 1))
    return tuple(float(c) for c in fit.convert(kind=np.polynomial.Polynomial).coef)


TENTH_ROOT = _tenth_root_coefficients()


NORMALISE_BLOCK = 2**18  # values a block of the eager normalisation: its temporaries in cache


def normalise(awareness: torch.Tensor) -> torch.Tensor:
    """Eq. (7): ``Z = zeta / (1 + zeta^10)^(1/10)``, overflow-free for any zeta > 0.

    Above 1 it equals ``(1 + zeta^-10)^(-1/10)``, so ``Z = min(zeta, 1) (1 + t)^(-1/10)``
    with ``t = min(zeta, 1/zeta)^10`` in [0, 1] on both sides: nothing overflows, and
    :data:`TENTH_ROOT` approximates the root there. Eager, large maps go a block of
    :data:`NORMALISE_BLOCK` values at a time: the polynomial's twenty passes then run in cache,
    where over whole ``[4, 64, 128, 128]`` maps they took 6 times as long
    (``docs/performance.md``); compiled, inductor fuses them into one loop.
    """
    if torch.compiler.is_compiling() or awareness.numel() <= NORMALISE_BLOCK:
        return _normalised(awareness)
    flat = awareness.reshape(-1)
    out = torch.empty_like(flat)
    for start in range(0, flat.numel(), NORMALISE_BLOCK):
        out[start:start + NORMALISE_BLOCK] = _normalised(flat[start:start + NORMALISE_BLOCK])
    return out.view(awareness.shape)


def _normalised(awareness: torch.Tensor) -> torch.Tensor:
    """:func:`normalise`'s formula, over the whole of ``awareness``."""
    # Below r = 0.2 the root rounds to 1 anyway; the floor keeps t a normal float, since
    # subnormal arithmetic is ~30x slower on x86 and long episodes decay zeta that far.
    # In place after the first few: each new tensor is fresh memory to write.
    r2 = torch.minimum(awareness, awareness.reciprocal()).clamp_min_(1e-3).square_()
    t = r2.square().square_().mul_(r2)
    root = t * TENTH_ROOT[-1] + TENTH_ROOT[-2]
    for c in reversed(TENTH_ROOT[:-2]):
        root.mul_(t).add_(c)
    return root.mul_(awareness.clamp_max(1.0))


def exploration_flags(sensed, last_visit_before, step, h_T: int):
    """e_il of (8b): agent i senses a cell whose record (before this step) is <= k - h_T."""
    stale = last_visit_before <= (step - h_T).to(last_visit_before.dtype).view(-1, 1, 1, 1)
    return sensed & stale


def explored_cells(position: torch.Tensor, last_visit_before: torch.Tensor, step, h_T: int,
                   free: torch.Tensor, sense_d2, alive: torch.Tensor | None = None):
    """``sum_l e_il`` of (8b) over the cells without obstacles (``free [H, W]``), ``[B, N]``
    float32: :func:`exploration_flags` of the disks of :func:`sense`, counted. Eager on the
    CPU over the disks' cells (a gather of ``B * N * K`` records), else over the maps, which
    inductor fuses into the step's loop over the cells."""
    height, width = free.shape
    if torch.compiler.is_compiling() or position.device.type != "cpu":
        sensed = sense(position, width, height, sense_d2, alive) & free
        explore = exploration_flags(sensed, last_visit_before, step, h_T)
        return explore.flatten(2).sum(-1, dtype=torch.float32)
    cell, inside = disk_cells(position, width, height, sense_d2, alive)
    record = last_visit_before.flatten(2).gather(-1, cell)  # [B, N, K]
    stale = record <= (step - h_T).to(record.dtype).view(-1, 1, 1)
    return (inside & free.flatten()[cell] & stale).sum(-1, dtype=torch.float32)


def initial_positions(b: int, p: CoverageParams, generator: torch.Generator,
                      device) -> torch.Tensor:
    """Distinct random cells ``[B, N, 2]``; with ``init="connected"`` each agent is drawn
    among the free cells within R of an agent already placed, so the graph is connected
    (``p.init`` chooses)."""
    m = p.width * p.height
    cells = torch.arange(m, device=device)
    cell_x, cell_y = cells % p.width, cells // p.width
    free = free_cells(p, device).flatten().expand(b, m).clone()  # nobody starts on an obstacle
    near = torch.ones(b, m, dtype=torch.bool, device=device)
    chosen = []
    for i in range(p.n_agents):
        allowed = free & near if p.init == "connected" else free
        score = torch.rand(b, m, generator=generator, device=device)
        cell = score.masked_fill(~allowed, -1.0).argmax(-1)
        chosen.append(cell)
        free[torch.arange(b, device=device), cell] = False
        if p.init == "connected":
            dx = cell_x - (cell % p.width).unsqueeze(-1)
            dy = cell_y - (cell // p.width).unsqueeze(-1)
            reach_i = dx * dx + dy * dy <= p.comm_d2
            near = reach_i if i == 0 else near | reach_i
    cell = torch.stack(chosen, 1)
    return torch.stack((cell % p.width, cell // p.width), -1)


def initial_state(position: torch.Tensor, p: CoverageParams,
                  failure_step: torch.Tensor | None = None) -> CoverageState:
    """The state at k = 0 for given positions ``[B, N, 2]`` and failure steps ``[B, N]``
    (None: no agent fails)."""
    b = position.shape[0]
    shape = (b, p.n_agents, p.height, p.width)
    awareness = torch.full(shape, p.zeta0, device=position.device)
    z_sum = (normalise(awareness) * free_cells(p, position.device)).flatten(2).sum(-1)
    return CoverageState(
        position=position,
        awareness=awareness,
        last_visit=torch.full(shape, float(NEVER), device=position.device),
        z_sum=z_sum,
        step=torch.zeros(b, dtype=torch.long, device=position.device),
        failure_step=failure_step,
    )


def record_age(state: CoverageState) -> torch.Tensor:
    """Steps since each agent's last-visit record (4) of each cell, ``[B, N, H, W]`` int64;
    a cell never seen counts as ``step``, the whole episode (no record is set at k = 0)."""
    k = state.step.view(-1, 1, 1, 1)
    return (k - state.last_visit.long()).clamp_max(k)

