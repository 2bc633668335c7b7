"""The model's parameters (:class:`CoverageParams`, validated), and the maps they name.

Everything in :mod:`covrl.envs` is batch first: ``B`` environments, ``N`` agents, maps
``[H, W]`` (row ``y``, column ``x``), ``M = H * W`` cells. Positions are integer cells
``(x, y)``. Distances are compared as squared numbers of cells against a precomputed integer
threshold (:func:`covrl.envs.grid.max_sq_cells`), which is exact and avoids any float
rounding at the disk's edge. ``docs/model.md`` states the contract and explains every choice.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from covrl.envs import shield
from covrl.envs.graph import TABLE_AGENTS, fiedler_table
from covrl.envs.grid import max_sq_cells

# Last-visit record of a cell nobody has sensed yet: <= k - h_T for every step k.
NEVER = -(2**30)


# The record is float32 (a compiled step runs float masks through one loop; int32 records
# cost it a third more time), exact for every step index below this bound.
EXACT_STEPS = 2**24


INITS = ("connected", "uniform")
CONSENSUS = ("neighbors", "component")
REWARDS = ("paper", "awareness")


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
    h_Z: float = 100.0                         # awareness level, in place of (8a), (8b)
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
        for name in ("h_A", "h_E", "h_T", "h_C", "h_D", "h_B", "h_S", "h_Z"):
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

