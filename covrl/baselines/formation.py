"""Formation sweep: the team keeps a connected row formation and sweeps the domain in
boustrophedon passes.

Agent 0 leads; agent i's slot is ``i * s`` cells east of the leader, on its row. The spacing
``s = min(2 sigma, R - 2)`` (in cells, at least 1) puts the sensing disks side by side where the
links allow and keeps every formation link *slack* in the sense of the connectivity shield
(:mod:`covrl.envs.shield`): a row in formation moves freely. The leader runs a stateless closed
tour (the move is a function of its cell, as in :mod:`covrl.baselines.lawnmower`, so it is
tabulated once per grid, ``tour [H, W]``) over ``K``
lanes, ``K`` even, about ``N s`` apart, from ``x = sigma`` to the last column that leaves room
for the row and a sensing radius to the east wall (closer to the walls where D is small):

- up even lanes and down odd lanes, between rows ``y_bot = sigma`` and ``y_top = H - 1 -
  sigma`` (clamped into D), east along ``y_top`` / ``y_bot`` from one lane to the next;
- from the bottom of the last lane into the return row ``y_bot - 1``, west along it to lane 0
  and up again;
- off the tour (at the start) it heads for it: vertically into ``[y_bot - 1, y_top]``, then
  horizontally to the nearest lane.

Followers step toward their slots, along the axis with the larger gap first. Every agent takes
its move only where the shield's mask allows it, else the other axis toward its goal, else
holds (the leader waits for its row). A follower that can take neither move toward its slot
steps toward its linked team-mate of the lowest rank instead, where that rank is below its
own (the same two moves toward that team-mate's cell, else it holds). Without that escape a
team can deadlock: a leader whose tour leads away from its only link, a follower whose slot
leads away from the leader, and that link at length R, which the shield lets neither end
lengthen. The mask is the env's ``("agents", "action_mask")`` where the env has the shield,
the same function of the positions made here where it has not. So with collision resolution
off (the evaluation setting) a connected team stays connected by the shield's guarantee.
Like the greedy baseline, it reads every agent's position (the leader's, to place each
follower). Where agents fail (``("agents", "alive")``), the first working agent leads and
the others take the slots in their order among the working.

``LocalFormationBaseline`` (``formation_local``) is the same sweep made decentralised: a
follower places its slot from a linked team-mate instead of the leader, ``(rank_i - rank_j) s``
cells east of team-mate j, taking the linked team-mate of the nearest lower rank (agent i - 1
in a row in formation), else that of the nearest higher rank, else holding. So an agent reads
its own position and its linked neighbours', as the shield's mask does, and the row is kept
one hop a step, with the lag that costs.

``TreeFormationBaseline`` (``formation_tree``) keeps the row over the shortest paths to the
leader instead: a follower places its slot from its *parent*, ``(rank_i - rank_parent) s``
cells east of it, and a blocked follower steps toward its parent. The parent is a linked
team-mate before the follower in the order of (hop count to the leader, rank): the one of the
nearest lower rank among those, else the first of them (one hop nearer the leader, of the
lowest rank). The hop counts are what ``N - 1`` rounds of messages over the links give (each
agent tells its linked team-mates its count, and keeps one more than the least it hears;
:func:`relay`), so an agent reads its own and its linked neighbours' positions and hop
counts: decentralised, with multi-hop messages where ``formation_local`` has none. Every
working agent but the leader has a parent, and every chain of parents ends at the leader, so
no part of the team settles as a row of its own; the one-hop sweep's can, and its row then
waits or cycles (a follower placed from a team-mate that is not between it and the leader).
Where failures split the team, the first working agent of each component (the lowest rank
the same messages reach) leads its component.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from covrl.baselines import baseline
from covrl.envs import CoverageEnv
from covrl.envs.coverage import working_agents
from covrl.envs.graph import comm_graph
from covrl.envs.grid import EAST, HOLD, NORTH, SOUTH, WEST
from covrl.envs.shield import MASK, action_mask


@baseline("formation")
class FormationBaseline(TensorDictModuleBase):
    """Reads ``("agents", "position") [B, N, 2]``; writes ``("agents", "action") [B, N]``."""

    def __init__(self, env: CoverageEnv):
        super().__init__()
        p = env.params
        # the env's mask where it has the shield (the same mask, made once a step)
        self.in_keys = [("agents", "position"), *([MASK] if p.shield else [])]
        self.out_keys = [("agents", "action")]
        self.width, self.height, self.comm_d2 = p.width, p.height, p.comm_d2
        n = p.n_agents
        sigma = max(1, int(min(p.sensing_radii) / p.cell_size))  # the smallest disk
        spacing = max(1, min(2 * sigma, math.isqrt(p.comm_d2) - 2))
        while n > 1 and spacing > 1 and (n - 1) * spacing > p.width - 2:
            spacing -= 1  # the row must fit with room for two lanes
        room = max(1, p.width - 1 - (n - 1) * spacing)  # the leader's last column
        x_lo = min(sigma, room - 1)  # lanes a sensing radius in from the walls where they fit
        x_hi = max(x_lo + 1, min(room, p.width - 1 - sigma - (n - 1) * spacing))
        band = max(1, n * spacing)
        lanes = max(2, math.ceil((x_hi - x_lo) / band) + 1)
        lanes += lanes % 2  # an even number: the last lane goes down, to the return row
        x = torch.linspace(x_lo, x_hi, lanes).round().long().unique()
        if len(x) % 2:
            x = x[:-1]  # too few columns for distinct lanes: drop to an even count
        self.spacing = spacing
        self.y_bot = min(max(1, sigma), p.height - 1)
        self.y_top = max(self.y_bot, p.height - 1 - sigma)
        self.register_buffer("lanes", x.to(env.device), persistent=False)
        cells = torch.stack(torch.meshgrid(torch.arange(p.width, device=env.device),
                                           torch.arange(p.height, device=env.device),
                                           indexing="xy"), -1)  # [H, W, 2], (x, y)
        self.register_buffer("tour", self.leader_move(cells.view(-1, 2)).view(p.height, p.width),
                             persistent=False)  # the leader's move from each cell

    def leader_move(self, position: torch.Tensor) -> torch.Tensor:
        """The tour's move from the leader's cells ``[B, 2]`` -> ``[B]``."""
        x, y = position[:, 0], position[:, 1]
        lane = (x.unsqueeze(-1) == self.lanes).long()  # [B, K]
        on_lane, k = lane.any(-1), lane.argmax(-1)
        last = len(self.lanes) - 1
        up = torch.where(y < self.y_top, NORTH, EAST)
        down = torch.where(y > self.y_bot, SOUTH, torch.where(k < last, EAST, SOUTH))
        tour = torch.where(k % 2 == 0, up, down)
        nearest = (self.lanes - x.unsqueeze(-1)).abs().argmin(-1)
        toward_lane = torch.where(self.lanes[nearest] > x, EAST, WEST)
        transfer = ((y == self.y_top) | (y == self.y_bot)) & (x < self.lanes[-1])
        between = torch.where(transfer, EAST, toward_lane)
        move = torch.where(on_lane, tour, between)
        ret = torch.where(x > self.lanes[0], WEST, NORTH)
        move = torch.where(y == self.y_bot - 1, ret, move)
        move = torch.where(y > self.y_top, SOUTH, move)
        return torch.where(y < self.y_bot - 1, NORTH, move)

    def leads(self, rank: torch.Tensor, alive: torch.Tensor, linked: torch.Tensor
              ) -> torch.Tensor:
        """Who runs the tour ``[B, N]``: the first working agent."""
        return (rank == 0) & alive

    def goals(self, position: torch.Tensor, rank: torch.Tensor, lead: torch.Tensor,
              linked: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Each agent's slot ``[B, N, 2]``, ``rank * spacing`` cells east of the leader
        (``lead [B, N]``, one-hot), then the cell a blocked follower steps toward instead
        ``[B, N, 2]`` and whether it has one ``[B, N]`` (:meth:`senior`). ``linked [B, N, N]``
        are the working agents' links."""
        b = position.shape[0]
        leader = position.gather(1, lead.long().argmax(-1).view(b, 1, 1).expand(b, 1, 2))
        slot = self.spacing * rank.clamp_min(0)
        return leader + torch.stack((slot, torch.zeros_like(slot)), -1), \
            *self.senior(position, rank, linked)

    @staticmethod
    def senior(position: torch.Tensor, rank: torch.Tensor, linked: torch.Tensor
               ) -> tuple[torch.Tensor, torch.Tensor]:
        """A blocked follower's linked team-mate of the lowest rank, where that rank is below
        its own: its cell ``[B, N, 2]``, and whether there is one ``[B, N]``."""
        n = position.shape[1]
        rank_of = torch.where(linked, rank.unsqueeze(-2), n)
        j = rank_of.argmin(-1, keepdim=True)  # [B, N, 1]
        below = rank_of.gather(-1, j).squeeze(-1) < rank
        return cell_of(position, j), below

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        position = td.get(("agents", "position"))
        alive = working_agents(td)
        rank = alive.long().cumsum(-1) - 1  # the slot of each working agent
        linked = comm_graph(position, self.comm_d2, alive)  # [B, i, j]
        lead = self.leads(rank, alive, linked)
        slot, senior, has_senior = self.goals(position, rank, lead, linked)
        first, second = toward(slot - position)
        tour = self.tour[position[..., 1], position[..., 0]]  # [B, N], the tour from each cell
        first = torch.where(lead, tour, first)
        second = torch.where(lead, HOLD, second)
        allowed = td.get(MASK, None)
        if allowed is None:
            allowed = action_mask(position, self.width, self.height, self.comm_d2, alive)
        action = first_allowed(allowed, first, second)
        # a follower blocked on the way to its slot steps toward a senior team-mate instead,
        # which gives their link back its slack
        blocked = (action == HOLD) & (first != HOLD) & ~lead & has_senior
        escape = first_allowed(allowed, *toward(senior - position))
        return td.set(("agents", "action"), torch.where(blocked, escape, action))


def toward(gap: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The moves that close ``gap [B, N, 2]`` (goal minus position): along the axis with the
    larger gap first, then the other (hold where there is no gap on it)."""
    along_x = torch.where(gap[..., 0] > 0, EAST, WEST)
    along_y = torch.where(gap[..., 1] > 0, NORTH, SOUTH)
    x_first = gap[..., 0].abs() >= gap[..., 1].abs()
    moving = gap.abs().sum(-1) > 0
    second_ok = torch.where(x_first, gap[..., 1] != 0, gap[..., 0] != 0)
    first = torch.where(moving, torch.where(x_first, along_x, along_y), HOLD)
    second = torch.where(moving & second_ok, torch.where(x_first, along_y, along_x), HOLD)
    return first, second


def first_allowed(allowed: torch.Tensor, first: torch.Tensor,
                  second: torch.Tensor) -> torch.Tensor:
    """``first`` where the mask ``allowed [B, N, 5]`` allows it, else ``second``, else hold."""
    ok_first = allowed.gather(-1, first.unsqueeze(-1)).squeeze(-1)
    ok_second = allowed.gather(-1, second.unsqueeze(-1)).squeeze(-1)
    return torch.where(ok_first, first, torch.where(ok_second, second, HOLD))


@baseline("formation_local")
class LocalFormationBaseline(FormationBaseline):
    """The formation sweep from linked team-mates only (the module's docstring)."""

    def goals(self, position: torch.Tensor, rank: torch.Tensor, lead: torch.Tensor,
              linked: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        n = position.shape[1]
        behind = rank.unsqueeze(-1) - rank.unsqueeze(-2)  # rank_i - rank_j
        preference = torch.where(behind > 0, behind, n - behind)  # nearest lower rank first
        j = preference.masked_fill(~linked, 3 * n).argmin(-1, keepdim=True)  # [B, N, 1]
        slot = slot_from(position, cell_of(position, j), self.spacing * behind.gather(-1, j),
                         linked.any(-1))
        return slot, *self.senior(position, rank, linked)


@baseline("formation_tree")
class TreeFormationBaseline(FormationBaseline):
    """The formation sweep kept over the shortest paths to the leader (the module's
    docstring)."""

    def leads(self, rank: torch.Tensor, alive: torch.Tensor, linked: torch.Tensor
              ) -> torch.Tensor:
        """The first working agent of each connected component (the lowest rank it hears of)."""
        n = rank.shape[-1]
        lowest = relay(torch.where(alive, rank, n), linked, lambda heard: heard)
        return alive & (lowest == rank)

    def parent(self, rank: torch.Tensor, lead: torch.Tensor, linked: torch.Tensor
               ) -> tuple[torch.Tensor, torch.Tensor]:
        """Each follower's parent ``[B, N, 1]`` and whether it has one ``[B, N]``: among its
        linked team-mates before it in (hop count to its leader, rank) order, the one of the
        nearest lower rank, else the first in that order. Parents come ever earlier in the
        order, so every chain of them ends at a leader; where the tree allows it, a follower
        keeps its place in the row behind the rank before it."""
        n = rank.shape[-1]
        hops = relay(torch.where(lead, 0, n), linked, lambda heard: heard + 1)  # n: no leader
        order = hops * (n + 1) + rank
        before = linked & (order.unsqueeze(-2) < order.unsqueeze(-1))  # [B, i, j]
        behind = rank.unsqueeze(-1) - rank.unsqueeze(-2)  # rank_i - rank_j
        lower = before & (behind > 0)
        nearest = torch.where(lower, behind, 2 * n).argmin(-1, keepdim=True)
        first = torch.where(before, order.unsqueeze(-2), (n + 1) ** 2).argmin(-1, keepdim=True)
        return torch.where(lower.any(-1, keepdim=True), nearest, first), before.any(-1)

    def goals(self, position: torch.Tensor, rank: torch.Tensor, lead: torch.Tensor,
              linked: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The slot from the parent, and the parent as the blocked follower's senior."""
        j, has = self.parent(rank, lead, linked)
        behind = rank.unsqueeze(-1) - rank.gather(-1, j.squeeze(-1)).unsqueeze(-1)
        parent = cell_of(position, j)
        return slot_from(position, parent, self.spacing * behind, has), parent, has


def cell_of(position: torch.Tensor, mate: torch.Tensor) -> torch.Tensor:
    """The cell ``[B, N, 2]`` of each agent's team-mate ``mate [B, N, 1]``."""
    return position.gather(1, mate.expand(*mate.shape[:2], 2))


def slot_from(position: torch.Tensor, mate: torch.Tensor, offset: torch.Tensor,
              has: torch.Tensor) -> torch.Tensor:
    """``offset [B, N, 1]`` cells east of a team-mate's cell ``mate [B, N, 2]`` where
    ``has [B, N]``, else the agent's own cell (it holds)."""
    target = mate + torch.cat((offset, torch.zeros_like(offset)), -1)
    return torch.where(has.unsqueeze(-1), target, position)


def relay(value: torch.Tensor, linked: torch.Tensor, hop) -> torch.Tensor:
    """What N - 1 rounds of messages over the links ``[B, N, N]`` make of ``value [B, N]``
    (ints): each round, every agent keeps the least of its own and ``hop(value_j)`` over its
    linked team-mates j; with ``hop`` adding one, the hop count from the agents at 0."""
    n = value.shape[-1]
    for _ in range(n - 1):
        heard = torch.where(linked, hop(value).unsqueeze(-2), torch.iinfo(value.dtype).max)
        value = torch.minimum(value, heard.amin(-1))
    return value
