"""The greedy baseline: its targets and moves by hand, and that it never disconnects."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import step_mdp

from covrl.baselines.greedy import GreedyBaseline
from covrl.envs import CoverageEnv
from covrl.envs.coverage import env_kwargs
from covrl.envs.grid import EAST, HOLD, NORTH, SOUTH, WEST
from covrl.evaluation.rollout import evaluate


def tensordict(position, z, width, height):
    """A one-env input: positions ``[N, 2]``, maps ``z [N, H, W]``."""
    position = torch.tensor([position])
    z = torch.as_tensor(z, dtype=torch.float32).unsqueeze(0)
    assert z.shape[-2:] == (height, width)
    agents = TensorDict({"position": position, "z": z}, batch_size=position.shape[:2])
    return TensorDict({"agents": agents}, batch_size=[1])


def act(policy, position, z, width, height):
    return policy(tensordict(position, z, width, height))["agents", "action"][0].tolist()


@pytest.mark.parametrize("gamma, expected", [(0.7, NORTH), (0.95, EAST)])
def test_deficit_discounted_by_distance(gamma, expected):
    # From (0, 0): deficit 0.5 one cell north, deficit 1 four cells east.
    # gamma 0.7: 0.5 * 0.7 = 0.35 > 0.7**4 = 0.24; gamma 0.95: 0.475 < 0.95**4 = 0.81.
    env = CoverageEnv(n_agents=1, grid_size=(6, 6))
    z = torch.ones(1, 6, 6)
    z[0, 1, 0], z[0, 0, 4] = 0.5, 0.0
    policy = GreedyBaseline(env, gamma=gamma)
    target = [0, 1] if expected == NORTH else [4, 0]
    assert policy.targets(torch.tensor([[[0, 0]]]), z.flatten(1)[None]).tolist() == [[target]]
    assert act(policy, [[0, 0]], z, 6, 6) == [expected]


def test_larger_gap_axis_first_and_never_away():
    env = CoverageEnv(n_agents=1, grid_size=(6, 6))
    policy = GreedyBaseline(env, gamma=1.0)
    for cell, expected in (((4, 3), EAST), ((3, 5), NORTH), ((0, 2), WEST), ((2, 0), SOUTH)):
        z = torch.ones(1, 6, 6)
        z[0, cell[1], cell[0]] = 0.0
        assert act(policy, [[2, 2]], z, 6, 6) == [expected], cell


def test_blocked_agent_steps_toward_its_neighbour_and_the_team_follows():
    # R = 1: agents on (1, 1) and (2, 1); agent 0 wants west, agent 1 wants east. West would
    # cut the link, so agent 0 steps onto agent 1's cell, and agent 1 may then go east.
    env = CoverageEnv(n_agents=2, grid_size=(5, 3), comm_range=1.0)
    z = torch.ones(2, 3, 5)
    z[0, 1, 0] = 0.0
    z[1, 1, 4] = 0.0
    assert act(GreedyBaseline(env), [[1, 1], [2, 1]], z, 5, 3) == [EAST, EAST]


def test_look_ahead_is_sequential():
    # R^2 = 2: agent 0 goes north to (1, 2), still linked to (2, 1). Agent 1 wants south, to
    # (2, 0): fine against agent 0's old cell (1, 1), but 5 > 2 away from its new one, so it
    # is refused; agent 1 closes in on agent 0 instead (north and west tie; north is first).
    env = CoverageEnv(n_agents=2, grid_size=(4, 4), comm_range=1.5)
    z = torch.ones(2, 4, 4)
    z[0, 3, 1] = 0.0
    z[1, 0, 2] = 0.0
    assert act(GreedyBaseline(env), [[1, 1], [2, 1]], z, 4, 4) == [NORTH, NORTH]


def test_disconnected_team_is_not_constrained():
    env = CoverageEnv(n_agents=2, grid_size=(6, 3), comm_range=1.0)
    z = torch.ones(2, 3, 6)
    z[0, 1, 0] = 0.0
    z[1, 1, 5] = 0.0
    assert act(GreedyBaseline(env), [[1, 1], [4, 1]], z, 6, 3) == [WEST, EAST]


def test_holds_when_nothing_is_left_to_gain_and_nobody_to_join():
    env = CoverageEnv(n_agents=1, grid_size=(4, 4))
    assert act(GreedyBaseline(env), [[0, 0]], torch.ones(1, 4, 4), 4, 4) == [HOLD]


@pytest.mark.parametrize("n_agents, comm_range", [(3, 1.5), (5, 2.0), (5, 4.0), (6, 1.0)])
def test_never_disconnects_a_connected_team_on_random_starts(n_agents, comm_range):
    env = CoverageEnv(num_envs=24, n_agents=n_agents, grid_size=(10, 8), sensing_radius=1.5,
                      comm_range=comm_range, collision_resolution=False, max_steps=1000,
                      seed=n_agents)
    policy = GreedyBaseline(env)
    td = env.reset()
    assert td["connected"].all()
    start = td["agents", "position"].clone()
    for _ in range(80):
        td = env.step(policy(td))
        assert td["next", "connected"].all()
        assert (td["next", "agents", "info", "boundary"] == 0).all()
        td = step_mdp(td)
    moved = (td["agents", "position"] - start).abs().sum(-1).float()
    assert moved.mean() > 2  # the team does travel, it does not just hold still


def test_shape_dtype_and_range():
    env = CoverageEnv(num_envs=6, n_agents=4, grid_size=(7, 5), seed=0)
    module = GreedyBaseline(env)
    action = module(env.reset())["agents", "action"]
    assert action.shape == (6, 4) and action.dtype == torch.int64
    assert ((action >= 0) & (action <= 4)).all()
    assert module.out_keys == [("agents", "action")]


@pytest.mark.parametrize("gamma", [0.0, -0.5, 1.5])
def test_bad_gamma_is_refused(gamma):
    with pytest.raises(ValueError, match="gamma"):
        GreedyBaseline(CoverageEnv(n_agents=2, grid_size=(4, 4)), gamma=gamma)


def test_evaluate_accepts_it(tiny_cfgs):
    env_cfg, eval_cfg = tiny_cfgs
    result = evaluate(GreedyBaseline(CoverageEnv(**env_kwargs(env_cfg))), env_cfg, eval_cfg,
                      progress=False)
    assert result["connectivity_score"] == 100.0
    assert 0 < result["mean_awareness"] < 1


def test_greedy_never_stands_on_an_obstacle():
    from covrl.envs.params import free_cells

    env = CoverageEnv(num_envs=2, obstacles="warehouse", seed=0, compile=False)
    policy, free = GreedyBaseline(env), free_cells(env.params, "cpu")
    td = env.reset()
    for _ in range(60):
        td = env.step(policy(td))["next"]
        x, y = td["agents", "position"].unbind(-1)
        assert free[y, x].all()
