"""Boustrophedon sweep: agent i covers strip i of N along a fixed closed tour.

The controller is stateless: the action is a function of the agent's own cell only, so the
"which column, which direction" state of a sweep must be encoded in the cell itself. A
stateless rule is a successor map on cells, and it visits every cell of the strip forever
only if it is a closed tour through all of them (a Hamiltonian cycle). The tour used, with
``c`` the column inside the strip (0..w-1) and ``y`` the row (0..H-1):

- rows 1..H-1 are swept column by column: up even columns, down odd columns, one step east
  at the end of each;
- row 0 is the return lane: west along it back to column 0, then up into the sweep again;
- if ``w`` is odd (the sweep would end at the top), the last two columns are swept as a
  two-wide zigzag instead (east on odd rows, west on even rows, one step down at each end),
  which ends at row 1 of the last column, next to the return lane.

Such a tour exists when ``w * H`` is even; when it is not (or ``w`` is 1), the strip is
widened by one column (eastwards, or westwards at the domain's east edge), so it shares that
column with a neighbour. An agent outside its strip walks east or west into it and joins the
tour wherever it lands. Every tour step is a real move, so the agent never holds and never
tries to leave D.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from covrl.baselines import baseline
from covrl.envs import CoverageEnv
from covrl.envs.grid import EAST, NORTH, SOUTH, WEST


def strips(n_agents: int, width: int, height: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Column range ``[x0, x1)`` of each agent's strip, ``[N]`` each: N near-equal ranges
    along x, each at least one column, widened by one where no closed tour exists."""
    i = torch.arange(n_agents)
    x0 = i * width // n_agents
    x1 = torch.maximum((i + 1) * width // n_agents, x0 + 1)
    odd = (x1 - x0) % 2 == 1
    widen = odd & ((height % 2 == 1) | (x1 - x0 == 1))
    east = widen & (x1 < width)
    west = widen & ~east & (x0 > 0)
    return torch.where(west, x0 - 1, x0), torch.where(east, x1 + 1, x1)


def tour_action(c: torch.Tensor, y: torch.Tensor, w: torch.Tensor, height: int) -> torch.Tensor:
    """The tour's move from column ``c`` of a ``w``-wide strip at row ``y`` (broadcast)."""
    up = torch.where(y == height - 1, EAST, NORTH)
    down = torch.where((y > 1) | (c == w - 1), SOUTH, EAST)
    sweep = torch.where(c % 2 == 0, up, down)
    zigzag = torch.where(y % 2 == 1, torch.where(c == w - 2, EAST, SOUTH),
                         torch.where(c == w - 1, WEST, SOUTH))
    sweep = torch.where((w % 2 == 1) & (c >= w - 2), zigzag, sweep)
    lane = torch.where(c == 0, NORTH, WEST)
    return torch.where(y == 0, lane, sweep)


@baseline("lawnmower")
class LawnmowerBaseline(TensorDictModuleBase):
    """Agent i sweeps columns ``strips(...)[0][i] .. strips(...)[1][i] - 1`` forever.

    Reads ``("agents", "position") [B, N, 2]``; writes ``("agents", "action") [B, N]`` int64.
    One tour of a ``w``-column strip takes ``w * H`` steps and senses every cell of it.
    """

    def __init__(self, env: CoverageEnv):
        super().__init__()
        self.in_keys = [("agents", "position")]
        self.out_keys = [("agents", "action")]
        width, height = env.params.grid_size
        x0, x1 = strips(env.n_agents, width, height)
        if ((x1 - x0) * height % 2 == 1).any():
            raise ValueError(f"grid_size={env.params.grid_size} with n_agents={env.n_agents}: the "
                             f"lawnmower needs a strip with an even number of cells (a closed "
                             f"tour); an odd x odd grid for one agent has none")
        self.height = height
        self.register_buffer("x0", x0.to(env.device), persistent=False)
        self.register_buffer("x1", x1.to(env.device), persistent=False)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        position = td.get(("agents", "position"))
        x, y = position[..., 0], position[..., 1]
        c = x - self.x0
        action = tour_action(c, y, self.x1 - self.x0, self.height)
        action = torch.where(x < self.x0, EAST, torch.where(x >= self.x1, WEST, action))
        return td.set(("agents", "action"), action)
