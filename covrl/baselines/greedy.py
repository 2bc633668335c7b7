"""Greedy deficit seeking with one-step connectivity maintenance.

Each agent scores every cell of its *own* awareness map by its deficit, discounted by how far
away it is,

    score_i(l) = (1 - Z_il) * gamma ** d_i(l),     d_i(l) = |x_l - x_i| + |y_l - y_i|,

(``d`` is the Manhattan distance in cells, the number of moves it takes to get there), and
heads for its best cell: of the moves that bring it closer, it prefers the one along the
axis with the larger remaining gap. ``gamma = 0.7`` was picked from {0.7, 0.8, 0.9, 0.95} on
the paper configurations with sigma = 5 and evaluation seed 7 (not the evaluation seed).

Connectivity is kept the way connectivity-maintenance controllers do it (Zavlanos & Pappas
2008; Sabattini et al. 2013), as a discrete one-step look-ahead on reachability: while the
team is connected, agents decide one at a time in index order, and agent i may only take a
move after which the graph on (agents < i at their chosen cells, agent i at the candidate
cell, agents > i where they are) is still connected. If no allowed move brings it closer to
its target, it steps toward its current neighbours (the smallest sum of squared distances to
them; the attraction term of those controllers) or, if no step does that, holds: without the
attraction two agents whose targets lie on opposite sides lock each other in place forever;
with it the team follows one of them. Holding is always allowed, since it leaves the
configuration agent i - 1 already checked; so with collision resolution off (the evaluation
setting) the positions the env ends up with are the last configuration checked, and a
connected team stays connected forever. When the team is not connected nothing is rejected.

Unlike the learned policies, which see only their own position and map, this controller
reads the positions of all agents (the premise of connectivity maintenance): it is a
baseline with more information than the policies it is compared with. Failed agents
(``("agents", "alive")``, where the env reports it) are left out of the graph it keeps.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from omegaconf import MISSING
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from covrl.baselines import BaselineConfig, baseline
from covrl.envs import CoverageEnv
from covrl.envs.coverage import working_agents
from covrl.envs.graph import comm_graph, graph
from covrl.envs.grid import HOLD
from covrl.envs.params import free_cells
from covrl.envs.physics import move


def connected(position: torch.Tensor, comm_d2: int, alive: torch.Tensor) -> torch.Tensor:
    """Whether the working agents (``alive [B, N]``) of each graph are connected:
    ``[B, ..., N, 2]`` -> ``[B, ...]``."""
    lead, (n, _) = position.shape[:-2], position.shape[-2:]
    working = alive.view(alive.shape[0], *(1,) * (len(lead) - 1), n).expand(*lead, n)
    return graph(position.reshape(-1, n, 2), comm_d2, working.reshape(-1, n)).connected.view(lead)


@dataclass
class GreedyConfig(BaselineConfig):
    gamma: float = MISSING  # a cell's score: (1 - Z) * gamma ** (distance in cells)


@baseline("greedy", GreedyConfig)
class GreedyBaseline(TensorDictModuleBase):
    """Reads ``("agents", "z") [B, N, H, W]`` (own Z map) and ``("agents",
    "position") [B, N, 2]`` of every agent; writes ``("agents", "action") [B, N]`` int64.

    ``gamma`` in (0, 1]: the discount per cell of distance (1: only the deficit counts;
    near 0: the nearest deficit wins).
    """

    def __init__(self, env: CoverageEnv, gamma: float = 0.7):
        super().__init__()
        if not 0 < gamma <= 1:
            raise ValueError(f"gamma={gamma!r} is not allowed: gamma must be in (0, 1]")
        self.in_keys = [("agents", "z"), ("agents", "position")]
        self.out_keys = [("agents", "action")]
        self.width, self.height = env.params.grid_size
        self.comm_d2 = env.params.comm_d2
        self.gamma = float(gamma)
        cells = torch.arange(self.width * self.height, device=env.device)
        self.register_buffer("cell_xy", torch.stack((cells % self.width,
                                                     cells // self.width), -1), persistent=False)
        # gamma ** d for every distance d a grid has, so a score is one look-up, not a power
        self.register_buffer("discount", self.gamma ** torch.arange(
            self.width + self.height, device=env.device).float(), persistent=False)
        self.register_buffer("actions", torch.arange(5, device=env.device), persistent=False)
        self.register_buffer("free", free_cells(env.params, env.device),
                             persistent=False)  # no obstacle

    def targets(self, position: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Best cell ``(x, y)`` of each agent ``[B, N, 2]`` from its map ``z [B, N, M]``."""
        # |dx| + |dy| as the sum of a column and a row term: [B, N, H, W] in one addition
        dx = (self.cell_xy[:self.width, 0] - position[..., :1]).abs()  # [B, N, W]
        dy = (self.cell_xy[::self.width, 1] - position[..., 1:]).abs()  # [B, N, H]
        distance = (dy.unsqueeze(-1) + dx.unsqueeze(-2)).flatten(-2)  # [B, N, M]
        score = (1.0 - z) * self.discount[distance]
        score = score.masked_fill(~self.free.flatten(), -1.0)  # never aim at an obstacle
        return self.cell_xy[score.argmax(-1)]

    def progress(self, position: torch.Tensor, z: torch.Tensor
                 ) -> tuple[torch.Tensor, torch.Tensor]:
        """The cell after each of the five moves ``[B, N, 5, 2]`` (a move out of D or into an
        obstacle stays put) and each move's progress toward the agent's target ``[B, N, 5]``:
        the gap along the move's axis where it closes it (the larger, the better, so diagonal
        trips alternate instead of L-turns), else <= 0."""
        b, n, _ = position.shape
        gap = self.targets(position, z) - position  # [B, N, 2]
        candidate, _ = move(position.unsqueeze(2).expand(b, n, 5, 2),
                            self.actions.expand(b, n, 5), self.free)
        return candidate, (gap.unsqueeze(2) * (candidate - position.unsqueeze(2))).sum(-1)

    def rank(self, progress: torch.Tensor, pull: torch.Tensor) -> torch.Tensor:
        """Each move's key, lowest best: the most progress toward the target, else the
        smallest ``pull`` (summed squared distance to the linked neighbours), holding on ties."""
        return torch.where(progress > 0, -progress, 2 * pull + (self.actions != HOLD).long())

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        position = td.get(("agents", "position"))
        b, n, _ = position.shape
        alive = working_agents(td)
        candidate, progress = self.progress(position, td.get(("agents", "z")).flatten(2))

        was_connected = connected(position, self.comm_d2, alive)  # [B]
        chosen = position.clone()
        action = torch.empty((b, n), dtype=torch.long, device=position.device)
        # Agents decide in index order, each seeing the earlier agents' choices: the
        # look-ahead is sequential by construction, so this loop is over agents, not envs.
        for i in range(n):
            trial = chosen.unsqueeze(1).repeat(1, 5, 1, 1)  # [B, 5, N, 2]
            trial[:, :, i] = candidate[:, i]
            ok = connected(trial, self.comm_d2, alive) | ~was_connected.unsqueeze(-1)  # [B, 5]
            # No allowed move toward the target: step toward the neighbours rather than hold
            # (see the module docstring); holding wins ties, so a move into the boundary is
            # never taken.
            offset = candidate[:, i].unsqueeze(2) - chosen.unsqueeze(1)  # [B, 5, N, 2]
            linked = comm_graph(chosen, self.comm_d2, alive)[:, i].unsqueeze(1)  # [B, 1, N]
            pull = ((offset * offset).sum(-1) * linked).sum(-1)  # [B, 5]
            key = self.rank(progress[:, i], pull)
            action[:, i] = key.masked_fill(~ok, torch.iinfo(key.dtype).max).argmin(-1)
            pick = action[:, i, None, None].expand(b, 1, 2)
            chosen[:, i] = candidate[:, i].gather(1, pick).squeeze(1)
        return td.set(("agents", "action"), action)
