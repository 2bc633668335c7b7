"""The lawnmower: strips, the closed tour of each strip, and sweeps in the real env."""

import pytest
import torch
from torchrl.envs.utils import step_mdp

from covrl.baselines.lawnmower import LawnmowerBaseline, strips, tour_action
from covrl.envs import CoverageEnv
from covrl.envs.coverage import env_kwargs
from covrl.envs.grid import EAST, NORTH, SOUTH, WEST
from covrl.evaluation.rollout import evaluate

STEP = {NORTH: (0, 1), SOUTH: (0, -1), EAST: (1, 0), WEST: (-1, 0)}


@pytest.mark.parametrize("n, width, height, expected", [
    (3, 7, 6, ([0, 2, 4], [2, 4, 7])),        # widths 2, 2, 3; H even: odd widths are fine
    (3, 7, 5, ([0, 2, 3], [2, 4, 7])),        # H odd: the odd strip at the east edge widens west
    (2, 7, 5, ([0, 3], [4, 7])),              # widths 3, 4 -> the first widens east, overlapping
    (4, 30, 30, ([0, 7, 15, 22], [7, 15, 22, 30])),
    (4, 3, 4, ([0, 0, 1, 1], [2, 2, 3, 3])),  # more agents than columns: 1-wide strips widen
])
def test_strips(n, width, height, expected):
    x0, x1 = strips(n, width, height)
    assert (x0.tolist(), x1.tolist()) == expected


def test_tour_by_hand():
    # A 2 x 3 strip: up column 0, over, down column 1 to row 1, down to the lane, west, up.
    w = torch.tensor(2)
    cells = {(0, 0): NORTH, (0, 1): NORTH, (0, 2): EAST, (1, 2): SOUTH, (1, 1): SOUTH,
             (1, 0): WEST}
    for (c, y), action in cells.items():
        assert tour_action(torch.tensor(c), torch.tensor(y), w, 3) == action, (c, y)
    # A 3 x 4 strip ends with a two-wide zigzag: (1, 3) E, (2, 3) S, (2, 2) W, (1, 2) S, ...
    w = torch.tensor(3)
    cells = {(0, 3): EAST, (1, 3): EAST, (2, 3): SOUTH, (2, 2): WEST, (1, 2): SOUTH,
             (1, 1): EAST, (2, 1): SOUTH, (2, 0): WEST, (1, 0): WEST, (0, 0): NORTH}
    for (c, y), action in cells.items():
        assert tour_action(torch.tensor(c), torch.tensor(y), w, 4) == action, (c, y)


@pytest.mark.parametrize("w, height", [(w, h) for w in range(2, 9) for h in range(2, 9)
                                       if w * h % 2 == 0])
def test_tour_is_one_closed_cycle_through_every_cell(w, height):
    c, y = (v.flatten() for v in torch.meshgrid(torch.arange(w), torch.arange(height),
                                                indexing="ij"))
    action = tour_action(c, y, torch.tensor(w), height)
    succ = {}
    for ci, yi, a in zip(c.tolist(), y.tolist(), action.tolist(), strict=True):
        dx, dy = STEP[a]
        succ[ci, yi] = (ci + dx, yi + dy)
    assert set(succ.values()) == set(succ)  # stays in the strip, a permutation of its cells
    cell, seen = (0, 0), set()
    while cell not in seen:
        seen.add(cell)
        cell = succ[cell]
    assert cell == (0, 0) and len(seen) == w * height  # one cycle, through all cells


@pytest.mark.parametrize("grid", [(7, 6), (7, 5), (8, 4)])
def test_each_agent_reaches_its_strip_and_visits_every_cell_of_it(grid):
    width, height = grid
    n, b = 3, 4
    env = CoverageEnv(num_envs=b, n_agents=n, grid_size=grid, init="uniform", seed=0,
                      collision_resolution=False, max_steps=1000, sensing_radius=1.0)
    policy = LawnmowerBaseline(env)
    x0, x1 = strips(n, width, height)
    period = int(((x1 - x0) * height).max())
    td = env.reset()
    positions = [td["agents", "position"]]
    for _ in range(width + 2 * period):
        td = env.step(policy(td))
        assert (td["next", "agents", "info", "boundary"] == 0).all()  # never bumps into D
        td = step_mdp(td)
        positions.append(td["agents", "position"])
    path = torch.stack(positions, 1)  # [B, T, N, 2]
    assert (path[:, 1:] != path[:, :-1]).any(-1).all()  # never holds
    tail = path[:, width:]  # every agent is in its strip after at most W steps
    assert ((tail[..., 0] >= x0) & (tail[..., 0] < x1)).all()
    for i in range(n):
        strip = {(x, y) for x in range(x0[i], x1[i]) for y in range(height)}
        tour = (int(x1[i] - x0[i]) * height)
        for e in range(b):
            last = {tuple(p) for p in tail[e, -tour:, i].tolist()}
            assert last == strip  # one tour covers the whole strip, each cell once
            assert torch.equal(tail[e, -1, i], tail[e, -1 - tour, i])  # and then repeats


def test_agent_outside_its_strip_walks_in():
    env = CoverageEnv(num_envs=1, n_agents=2, grid_size=(8, 4), init="uniform", seed=0)
    td = env.reset()
    td["agents", "position"] = torch.tensor([[[6, 2], [1, 3]]])  # strips [0, 4) and [4, 8)
    assert LawnmowerBaseline(env)(td)["agents", "action"].tolist() == [[WEST, EAST]]


def test_shape_dtype_and_batch():
    env = CoverageEnv(num_envs=5, n_agents=4, grid_size=(9, 6), seed=1)
    action = LawnmowerBaseline(env)(env.reset())["agents", "action"]
    assert action.shape == (5, 4) and action.dtype == torch.int64
    assert ((action >= 0) & (action <= 3)).all()


def test_odd_by_odd_single_agent_grid_is_refused():
    with pytest.raises(ValueError, match="grid_size"):
        LawnmowerBaseline(CoverageEnv(n_agents=1, grid_size=(5, 3)))


def test_evaluate_accepts_it(tiny_cfgs):
    env_cfg, eval_cfg = tiny_cfgs
    result = evaluate(LawnmowerBaseline(CoverageEnv(**env_kwargs(env_cfg))), env_cfg, eval_cfg,
                      progress=False)
    assert 0 < result["mean_awareness"] < 1 and 0 <= result["connectivity_score"] <= 100
