"""The formation sweep: a closed leader tour, the row it keeps, and a team that stays connected."""

import pytest
import torch
from torchrl.envs.utils import step_mdp

from covrl.baselines import FormationBaseline
from covrl.baselines.formation import EAST, NORTH, SOUTH, WEST
from covrl.envs import CoverageEnv


def test_spacing_lanes_and_rows_follow_sigma_and_r():
    env = CoverageEnv(n_agents=4, sensing_radius=5.0, comm_range=5.0)  # 30 x 30
    policy = FormationBaseline(env)
    assert policy.spacing == 3  # min(2 sigma = 10, R - 2 = 3)
    assert (policy.y_bot, policy.y_top) == (5, 24)
    lanes = policy.lanes.tolist()
    assert lanes[0] == 5 and lanes[-1] == 29 - 5 - 9 and len(lanes) % 2 == 0


def test_the_leader_tour_is_closed_and_visits_every_lane():
    env = CoverageEnv(n_agents=3, grid_size=(20, 12), sensing_radius=2.0, comm_range=6.0)
    policy = FormationBaseline(env)
    moves = {NORTH: (0, 1), SOUTH: (0, -1), EAST: (1, 0), WEST: (-1, 0)}
    cell = (int(policy.lanes[0]), policy.y_bot)
    seen, path = set(), []
    for _ in range(2000):
        path.append(cell)
        if cell in seen:
            break
        seen.add(cell)
        dx, dy = moves[int(policy.leader_move(torch.tensor([cell]))[0])]
        cell = (cell[0] + dx, cell[1] + dy)
        assert 0 <= cell[0] < 20 and 0 <= cell[1] < 12
    assert path[-1] == path[0]  # back where it started: a closed tour
    assert {x for x, _ in path} >= set(policy.lanes.tolist())
    assert {y for _, y in path} == set(range(policy.y_bot - 1, policy.y_top + 1))


@pytest.mark.parametrize("n_agents, sigma, comm_range", [(2, 7.0, 15.0), (4, 5.0, 5.0),
                                                         (6, 7.0, 5.0), (8, 2.0, 3.0)])
def test_a_connected_team_stays_connected_and_forms_its_row(n_agents, sigma, comm_range):
    env = CoverageEnv(num_envs=16, n_agents=n_agents, sensing_radius=sigma,
                      comm_range=comm_range, collision_resolution=False, seed=1)
    policy = FormationBaseline(env)
    td = env.reset()
    for _ in range(300):
        td = env.step(policy(td))
        assert td["next", "connected"].all()
        td = step_mdp(td)
    position = td["agents", "position"]
    offset = position - position[:, :1]
    slot = policy.spacing * torch.arange(n_agents)
    off_slot = (offset[..., 1].abs() + (offset[..., 0] - slot).abs()).float()
    assert (off_slot <= 2).float().mean() > 0.9
