"""The coverage model as pure tensor functions, one per equation of the paper.

Everything is batch first: ``B`` environments, ``N`` agents, maps ``[H, W]`` (row ``y``,
column ``x``), ``M = H * W`` cells. Positions are integer cells ``(x, y)``. Distances are
compared as squared numbers of cells against a precomputed integer threshold (see
:func:`max_sq_cells`), which is exact and avoids any float rounding at the disk's edge.
``docs/model.md`` states the contract this module implements and explains every choice.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from covrl.envs import shield, views
from covrl.envs.grid import HOLD, MOVES, max_sq_cells, off_diagonal, pairwise_sq_dist

# Last-visit record of a cell nobody has sensed yet: <= k - h_T for every step k.
NEVER = -(2**30)
# The record is float32 (a compiled step runs float masks through one loop; int32 records
# cost it a third more time), exact for every step index below this bound.
EXACT_STEPS = 2**24
REWARD_TERMS = ("awareness_gain", "exploration", "connectivity", "boundary", "collision",
                "awareness", "overlap")


INITS = ("connected", "uniform")
CONSENSUS = ("neighbors", "component")
REWARDS = ("paper", "team", "awareness", "refresh")


def _require(ok: bool, name: str, value, allowed: str) -> None:
    if not ok:
        raise ValueError(f"{name}={value!r} is not allowed: {name} must be {allowed}")


@dataclass(frozen=True)
class CoverageParams:
    """The model's parameters, in the paper's units, and the cell counts derived from them.

    This is the one list of the model's parameters; its defaults are the paper preset, and
    ``covrl/conf/env/paper.yaml`` gives the command line the same values (a test holds the two
    equal). Construction validates every value (``ValueError`` naming the parameter, its value
    and the allowed range) and derives ``width``, ``height`` and the radii as squared cell
    counts (see :func:`max_sq_cells`). Frozen and hashable, so ``torch.compile`` treats it as
    a constant. ``docs/model.md`` explains each parameter.
    """

    n_agents: int = 4                          # N
    grid_size: tuple[int, int] = (30, 30)      # (W, H) cells
    cell_size: float = 1.0                     # mu, metres
    sensing_radius: float | tuple[float, ...] = 5.0  # sigma, or sigma_i per agent, metres (2)
    comm_range: float = 15.0                   # R, metres (section II-A)
    alpha: float | tuple[tuple[float, ...], ...] | str = 0.1  # decay, or alpha_l per cell (1)
    beta: float | tuple[float, ...] = 1.0      # sensing strength, or beta_i per agent (2)
    zeta0: float = 0.01                        # initial awareness (1)
    max_steps: int = 500                       # episode length
    collision_resolution: bool = True          # the NE/SW pass of section III-B-1
    collision_distance: float | None = None    # d_c of (8e), metres; None: cell_size
    init: str = "connected"                    # initial positions: INITS
    consensus: str = "neighbors"               # who shares in (1), (4): CONSENSUS
    h_A: float = 2.0                           # (8a)
    h_E: float = 10.0                          # (8b)
    h_T: int = 50                              # (8b), steps
    h_C: float = 0.5                           # (8c), reward
    h_D: float = 20.0                          # (8c), penalty magnitude
    h_B: float = 1.0                           # (8d), penalty magnitude
    h_S: float = 20.0                          # (8e), penalty magnitude
    h_Z: float = 100.0                         # awareness (level or refresh), for (8a), (8b)
    h_O: float = 0.0                           # overlap of sensing disks (not in the paper)
    reward: str = "paper"                      # how (8a), (8b) are paid: REWARDS
    shield: bool = False                       # output the connectivity shield's mask
    view_radius: int = 0                       # output local_view of this radius; 0: off
    coarse_size: int = 0                       # output coarse_view of this size; 0: off
    last_move: bool = False                    # output each agent's previous move
    obstacles: tuple[tuple[bool, ...], ...] | str | None = None  # [H][W], True: blocked
    failure_prob: float = 0.0                  # chance an agent fails, per agent and step
    width: int = field(init=False)
    height: int = field(init=False)
    sensing_radii: tuple[float, ...] = field(init=False)  # sigma_i, one per agent
    betas: tuple[float, ...] = field(init=False)          # beta_i, one per agent
    sense_d2: tuple[int, ...] = field(init=False)         # sigma_i in squared cells
    comm_d2: int = field(init=False)
    collision_d2: int = field(init=False)
    n_free: int = field(init=False)            # cells not blocked by an obstacle
    # the per-cell maps as tensors, made once here rather than at every step (not compared
    # or hashed: the fields they come from are)
    free: torch.Tensor | None = field(init=False, compare=False, repr=False)  # [H, W], CPU
    decay: float | torch.Tensor = field(init=False, compare=False, repr=False)  # alpha
    link_moves: torch.Tensor | None = field(init=False, compare=False, repr=False)  # shield
    lambda2_table: torch.Tensor | None = field(init=False, compare=False, repr=False)  # fiedler

    def __post_init__(self) -> None:
        _require(len(self.grid_size) == 2 and min(self.grid_size) >= 2, "grid_size",
                 self.grid_size, "(W, H) with W, H >= 2")
        w, h = self.grid_size
        # sense computes cell coordinates in float32, exact below 2**22 cells
        _require(w * h < 2**22, "grid_size", self.grid_size, "(W, H) with W * H < 4194304 cells")
        _require(1 <= self.n_agents <= w * h, "n_agents", self.n_agents,
                 f"between 1 and the number of cells ({w * h})")
        for name in ("cell_size", "zeta0", "max_steps"):
            _require(getattr(self, name) > 0, name, getattr(self, name), "> 0")
        _require(self.max_steps < EXACT_STEPS, "max_steps", self.max_steps,
                 f"< {EXACT_STEPS} (the last-visit record holds step indices in float32)")
        per_agent = {name: self._per_agent(name) for name in ("sensing_radius", "beta")}
        _require(self.comm_range >= 0, "comm_range", self.comm_range, ">= 0")
        _require(0 <= self.failure_prob <= 1, "failure_prob", self.failure_prob, "in [0, 1]")
        self._decay_map()
        n_free = self._obstacle_map()
        _require(self.init in INITS, "init", self.init, f"one of {INITS}")
        _require(self.consensus in CONSENSUS, "consensus", self.consensus, f"one of {CONSENSUS}")
        _require(self.reward in REWARDS, "reward", self.reward, f"one of {REWARDS}")
        _require(self.view_radius >= 0, "view_radius", self.view_radius, ">= 0 (0: off)")
        _require(0 <= self.coarse_size <= min(self.grid_size), "coarse_size", self.coarse_size,
                 f"in 0..{min(self.grid_size)} (0: off; at most the grid's shorter side)")
        _require(self.n_agents == 1 or self.init != "connected"
                 or self.comm_range >= self.cell_size, "comm_range", self.comm_range,
                 f">= cell_size ({self.cell_size}) for init='connected' with {self.n_agents} "
                 f"agents (no two distinct cells are closer than one cell)")
        collision_distance = (self.cell_size if self.collision_distance is None
                              else self.collision_distance)
        _require(collision_distance >= 0, "collision_distance", self.collision_distance, ">= 0")
        for name in ("h_A", "h_E", "h_T", "h_C", "h_D", "h_B", "h_S", "h_Z", "h_O"):
            _require(getattr(self, name) >= 0, name, getattr(self, name),
                     ">= 0 (the sign of each term is in eq. 8)")
        derived = dict(grid_size=(int(w), int(h)), width=int(w), height=int(h),
                       sensing_radii=per_agent["sensing_radius"], betas=per_agent["beta"],
                       sense_d2=tuple(max_sq_cells(r, self.cell_size)
                                      for r in per_agent["sensing_radius"]),
                       comm_d2=max_sq_cells(self.comm_range, self.cell_size),
                       collision_d2=max_sq_cells(collision_distance, self.cell_size),
                       n_free=n_free,
                       free=None if self.obstacles is None else ~torch.tensor(self.obstacles),
                       decay=self.alpha if isinstance(self.alpha, (int, float))
                       else torch.tensor(self.alpha, dtype=torch.float32))
        derived["link_moves"] = (shield.link_moves(derived["comm_d2"], max(w, h) - 1)
                                 if self.shield else None)
        derived["lambda2_table"] = (fiedler_table(self.n_agents)
                                    if 2 <= self.n_agents <= TABLE_AGENTS else None)
        for name, value in derived.items():
            object.__setattr__(self, name, value)


    def _obstacle_map(self) -> int:
        """``obstacles``: None, an ``[H][W]`` nested list of bools (row ``y``; True: blocked)
        or the path of a ``.npy`` (bools) or ``.png`` (dark pixels blocked) of one, or the
        name of a map shipped in ``covrl/data/maps``; stored as a tuple of rows. Returns the
        number of free cells."""
        w, h = self.grid_size
        if self.obstacles is None:
            return w * h
        blocked = load_obstacles(self.obstacles) if isinstance(self.obstacles, str) \
            else np.asarray(self.obstacles, dtype=bool)
        _require(blocked.shape == (h, w), "obstacles", f"a map of shape {blocked.shape}",
                 f"None or one bool per cell, shape [H, W] = [{h}, {w}]")
        n_free = int((~blocked).sum())
        _require(n_free >= self.n_agents, "obstacles", f"a map with {n_free} free cells",
                 f"a map that leaves at least n_agents={self.n_agents} cells free")
        object.__setattr__(self, "obstacles", tuple(tuple(bool(c) for c in row)
                                                    for row in blocked))
        return n_free

    def _decay_map(self) -> None:
        """``alpha`` as a number, or one per cell: an ``[H][W]`` nested list (row ``y``) or the
        path of a ``.npy`` file holding one, stored as a tuple of rows (hashable)."""
        alpha = self.alpha
        if isinstance(alpha, str):
            try:
                alpha = np.load(alpha, allow_pickle=False)
            except (OSError, ValueError) as error:
                raise ValueError(f"alpha={self.alpha!r} is not allowed: a path must name a "
                                 f".npy file of an [H, W] array ({error})") from error
        if isinstance(alpha, (int, float)):
            _require(0 < alpha < 1, "alpha", alpha, "in the open interval (0, 1)")
            return
        cells = np.asarray(alpha, dtype=np.float64)
        w, h = self.grid_size
        _require(cells.shape == (h, w), "alpha", f"an array of shape {cells.shape}",
                 f"a number or one value per cell, shape [H, W] = [{h}, {w}]")
        _require(bool(((cells > 0) & (cells < 1)).all()), "alpha",
                 f"a map with values in [{cells.min()}, {cells.max()}]",
                 "in the open interval (0, 1) in every cell")
        object.__setattr__(self, "alpha", tuple(tuple(float(a) for a in row) for row in cells))

    def _per_agent(self, name: str) -> tuple[float, ...]:
        """One positive value per agent from a number or a list of ``n_agents`` numbers (a
        list is stored as a tuple, so that the parameters stay hashable)."""
        value = getattr(self, name)
        if isinstance(value, (list, tuple)):
            _require(len(value) == self.n_agents, name, value,
                     f"a number or a list of n_agents={self.n_agents} numbers")
            values = tuple(float(v) for v in value)
            object.__setattr__(self, name, values)
        else:
            values = (float(value),) * self.n_agents
        _require(min(values) > 0, name, value, "> 0 (every entry of a list)")
        return values


MAPS_DIR = Path(__file__).resolve().parent.parent / "data" / "maps"


def load_obstacles(source: str) -> np.ndarray:
    """An obstacle map ``[H, W]`` bool (True: blocked) from a ``.npy`` of bools, a ``.png``
    (pixels darker than mid-grey are blocked; row 0 of the image is the top, ``y = H - 1``),
    or the name of a map in :data:`MAPS_DIR` (``rooms``, ``warehouse``)."""
    path = Path(source)
    if not path.exists() and (MAPS_DIR / f"{source}.npy").exists():
        path = MAPS_DIR / f"{source}.npy"
    try:
        if path.suffix == ".png":
            import imageio.v3 as iio

            image = np.asarray(iio.imread(path), dtype=np.float64)
            grey = image[..., :3].mean(-1) if image.ndim == 3 else image
            return (grey < 0.5 * (255 if grey.max() > 1 else 1))[::-1]
        return np.asarray(np.load(path, allow_pickle=False), dtype=bool)
    except (OSError, ValueError) as error:
        shipped = sorted(p.stem for p in MAPS_DIR.glob("*.npy"))
        raise ValueError(f"obstacles={source!r} is not allowed: obstacles must be a .npy or "
                         f".png file or one of the shipped maps {shipped} ({error})") from error


def free_cells(p: CoverageParams, device) -> torch.Tensor:
    """``[H, W]`` bool, True where an agent may stand (every cell without obstacles).
    Without obstacles a fresh ``ones``, which ``torch.compile`` folds away (read from
    ``p.free`` it would be a graph input, and the compiled step 20% slower)."""
    if p.obstacles is None:
        return torch.ones(p.height, p.width, dtype=torch.bool, device=device)
    return p.free.to(device)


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


def pair_alive(alive: torch.Tensor) -> torch.Tensor:
    """``[B, N, N]``: both agents of the pair work."""
    return alive.unsqueeze(-1) & alive.unsqueeze(-2)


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
    take no part."""
    height, width = free.shape
    resolved = [position[:, 0]]
    for i in range(1, position.shape[1]):
        here = position[:, i]
        same = (torch.stack(resolved, 1) == here.unsqueeze(1)).all(-1)  # [B, i]
        if alive is not None:
            same &= alive[:, :i] & alive[:, i:i + 1]
        clash = same.any(-1, keepdim=True)
        ne, sw = here + 1, here - 1
        ne_in = (ne[:, 0] < width) & (ne[:, 1] < height)
        ne_ok = ne_in & free[ne[:, 1].clamp_max(height - 1), ne[:, 0].clamp_max(width - 1)]
        sw_in = (sw >= 0).all(-1)
        sw_ok = sw_in & free[sw[:, 1].clamp_min(0), sw[:, 0].clamp_min(0)]
        resolved.append(torch.where(clash & ne_ok.unsqueeze(-1), ne,
                                    torch.where(clash & sw_ok.unsqueeze(-1), sw, here)))
    return torch.stack(resolved, 1)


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


def _strength(betas, device) -> torch.Tensor:
    """``beta_i`` of (2) shaped ``[N, 1, 1]`` to broadcast over ``[B, N, H, W]`` maps."""
    return torch.tensor(betas, device=device, dtype=torch.float32).view(-1, 1, 1)


def sensing_gain(sensed: torch.Tensor, neighbourhood: torch.Tensor, betas) -> torch.Tensor:
    """The sum of (1): ``sum_{j in N_i} s_jl`` with ``s_jl = beta_j`` where j senses cell l,
    ``[B, N, H, W]``; ``betas``: one strength per agent, ``N`` floats."""
    strength = _strength(betas, sensed.device)
    gain = torch.where(sensed, strength, 0.0)
    for offset, linked in _links(neighbourhood, sensed.dim() - 2):
        gain = gain + torch.where(linked & sensed.roll(-offset, 1), strength.roll(-offset, 0),
                                  0.0)
    return gain


def update_awareness(awareness, gain, neighbourhood, alpha):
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
    latest = neighbourhood_max(awareness, neighbourhood).clamp_min(tiny / keep)
    return (keep * latest + gain).clamp_min(tiny)


def update_last_visit(last_visit, gain, neighbourhood, step):
    """Eq. (4): ``k`` where some j in N_i senses the cell now (``gain > 0``: every beta_j is
    positive), else the neighbourhood's latest record. ``step``: [B], the new time index k."""
    now = step.to(last_visit.dtype).view(-1, 1, 1, 1)
    return torch.where(gain > 0, now, neighbourhood_max(last_visit, neighbourhood))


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


def team_gain_and_exploration(state: CoverageState, z, sensed, reach, step, h_T: int, free):
    """``reward="team"``: (8a) and (8b) on what agent i's connected component knows, the
    cell-wise max over its members of Z (before and after the step) and of the last-visit
    record, instead of i's own map. A team-mate's fresh sighting is no longer stale to i, so
    splitting up stops paying. Returns ``gain [B, N]`` and ``explore [B, N, H, W]``; cells
    with obstacles (``free [H, W]`` False) count for neither."""
    before = (neighbourhood_max(normalise(state.awareness), reach) * free).flatten(2).sum(-1)
    after = (neighbourhood_max(z, reach) * free).flatten(2).sum(-1)
    record = neighbourhood_max(state.last_visit, reach)
    return after - before, exploration_flags(sensed & free, record, step, h_T)


def lasting(zeta: torch.Tensor, alpha) -> torch.Tensor:
    """How many steps' worth of awareness a cell's raw ``zeta`` holds if nobody senses it
    again: ``sum_{k >= 0} min(zeta (1 - alpha)^k, 1)``, in closed form. It is 1 a step for
    the ``m`` steps that ``zeta`` stays at or above 1, then a geometric tail; ``min(zeta, 1)``
    stands in for Z of (7), which it bounds within 7%."""
    rate = -torch.log1p(-alpha)
    m = torch.where(zeta >= 1, torch.floor(torch.log(zeta.clamp_min(1)) / rate) + 1, 0.0)
    return m + zeta * torch.exp(-m * rate) / alpha


def refresh_level(awareness, sensed, p: CoverageParams, working, free) -> torch.Tensor:
    """``reward="refresh"``: each agent's part of the awareness the team's sensing adds at
    this step, counted over the steps it lasts, ``[B, N]``.

    The team's record of a cell is the freshest working agent's raw zeta; decayed by (1) it
    is ``d``, and this step's sensing (every working agent's beta where it senses) lifts it to
    ``d + g``. The sensing is worth ``lasting(d + g) - lasting(d)``: summed over the steps of
    an episode these telescope to the sum of the team record's awareness, the level reward's
    quantity, but each is paid when the sensing happens. Each agent gets the part
    ``beta_i s_il / g`` of each cell's worth, so two agents over one cell split it; the team's
    total is scaled by ``N / M`` to match the level reward's mean Z per agent.
    ``free [H, W]`` (0 where blocked), ``working [B, N]`` or None.
    """
    tiny = torch.finfo(awareness.dtype).tiny
    sensing = torch.where(sensed, _strength(p.betas, sensed.device), 0.0)
    record = awareness if working is None else \
        torch.where(working[..., None, None], awareness, tiny)
    alpha = torch.as_tensor(p.decay, device=awareness.device)
    decayed = (1.0 - alpha) * record.amax(1)  # [B, H, W]
    total = sensing.sum(1)
    worth = (lasting(decayed + total, alpha) - lasting(decayed, alpha)) * free
    share = sensing / total.clamp_min(tiny).unsqueeze(1)
    return (share * worth.unsqueeze(1)).flatten(2).sum(-1) * (p.n_agents / p.n_free)


def disk_overlap(position: torch.Tensor, p: CoverageParams,
                 alive: torch.Tensor | None = None) -> torch.Tensor:
    """How much agent i's sensing disk overlaps its team-mates', ``[B, N]``:
    sum over j != i of max(0, 1 - mu ||q_i - q_j|| / (sigma_i + sigma_j)), so 1 for each
    team-mate on the same cell and 0 once two disks no longer meet. Failed agents count for
    nobody."""
    distance = pairwise_sq_dist(position).float().sqrt() * p.cell_size
    radii = torch.tensor(p.sensing_radii, device=position.device)
    share = (1.0 - distance / (radii.unsqueeze(-1) + radii)).clamp_min(0.0)
    pairs = off_diagonal(p.n_agents, position.device)
    pairs = pairs if alive is None else pairs & pair_alive(alive)
    return (share * pairs).sum(-1)


def reward_terms(p: CoverageParams, gain, explored, level, overlap, connected, out_of_bounds,
                 collided, alive) -> dict[str, torch.Tensor]:
    """Eqs. (8a)-(8e), each ``[B, N]``, ``awareness`` and ``overlap``; (8f) is their sum.
    ``gain [B, N]``: the change of the summed Z that (8a) weighs; ``explored [B, N]``: the
    number of cells (8b) pays for; ``level [B, N]``: the own map's mean Z that ``awareness``
    weighs (what Table I's mean awareness averages over the steps); ``overlap [B, N]``:
    :func:`disk_overlap`, weighed by ``h_O`` (0 in the paper). Each is 0 where its reward does
    not pay it (``reward="awareness"``: ``gain`` and ``explored``; the others: ``level``). A
    failed agent (``alive [B, N]`` False) gets 0."""
    connectivity = torch.where(connected, p.h_C, -p.h_D).unsqueeze(-1)
    terms = {
        "awareness_gain": p.h_A * gain,
        "exploration": p.h_E * explored,
        "connectivity": connectivity.expand_as(gain),
        "boundary": -p.h_B * out_of_bounds.float(),
        "collision": -p.h_S * collided.float(),
        "awareness": p.h_Z * level,
        "overlap": -p.h_O * overlap,
    }
    return terms if alive is None else {k: torch.where(alive, v, 0.0) for k, v in terms.items()}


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
        out["local_view"] = views.local_view(state.position, z, g.adjacency, p.view_radius)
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

    sensed = sense(position, p.width, p.height, p.sense_d2, working)
    gain = sensing_gain(sensed, neighbourhood, p.betas)
    # a failed agent has only itself as neighbour and senses nothing: with no decay its
    # maps (awareness and last-visit record) stay as they were
    decay = p.decay if working is None else \
        torch.as_tensor(p.decay, device=position.device) * working[..., None, None]
    awareness = update_awareness(state.awareness, gain, neighbourhood, decay)
    last_visit = update_last_visit(state.last_visit, gain, neighbourhood, k)

    new = CoverageState(position, awareness, last_visit, state.z_sum, k, state.failure_step)
    out = outputs(new, g, p)
    z_sum = out["z_sum"]
    zeros = torch.zeros_like(z_sum)
    if p.reward == "awareness":  # the level of Z in place of (8a), (8b)
        gain, explored, level = zeros, zeros, out["mean_z"]
    elif p.reward == "refresh":  # the same level, paid to whoever restores it
        level = refresh_level(state.awareness, sensed, p, working, free)
        gain, explored = zeros, zeros
    else:
        if p.reward == "team":
            gain, explore = team_gain_and_exploration(state, out["z"], sensed, g.reach, k,
                                                      p.h_T, free)
        else:
            gain = z_sum - state.z_sum
            explore = exploration_flags(sensed & free, state.last_visit, k, p.h_T)
        explored, level = explore.flatten(2).sum(-1, dtype=torch.float32), zeros
    overlap = disk_overlap(position, p, working) if p.h_O else zeros
    terms = reward_terms(p, gain, explored, level, overlap, g.connected, out_of_bounds,
                         collided, working)
    out.update(reward=sum(terms.values()), collided=collided, **terms)
    return new._replace(z_sum=z_sum), out


def record_age(state: CoverageState) -> torch.Tensor:
    """Steps since each agent's last-visit record (4) of each cell, ``[B, N, H, W]`` int64;
    a cell never seen counts as ``step``, the whole episode (no record is set at k = 0)."""
    k = state.step.view(-1, 1, 1, 1)
    return (k - state.last_visit.long()).clamp_max(k)


def compiled_step(**kwargs):
    """:func:`step` through ``torch.compile`` (``kwargs`` go to it), by default with static
    shapes: one graph per (B, N, H, W), its cell-wise work fused into a few loops over the
    cells (``docs/performance.md``)."""
    return torch.compile(step, **{"dynamic": False, **kwargs})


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
