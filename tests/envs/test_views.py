"""The learning observations and the team reward, against hand-computed cases."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from covrl.envs import CoverageEnv
from covrl.envs.views import coarse_view, local_view

HOLD = 4


def pos(*cells):
    return torch.tensor([cells], dtype=torch.long)


def test_local_view_window_outside_flag_and_linked_mates():
    # 5 x 4 grid; Z = cell index / 100 so every cell is recognisable
    z = (torch.arange(20, dtype=torch.float32) / 100).view(1, 1, 4, 5).repeat(1, 3, 1, 1)
    position = pos((0, 0), (1, 1), (4, 3))
    adjacency = torch.tensor([[[False, True, False], [True, False, False],
                               [False, False, False]]])
    view = local_view(position, z, adjacency, radius=1)[0]  # [N, 3, 3, 3]
    # agent 0 at the corner: window rows dy = -1, 0, 1, columns dx = -1, 0, 1
    torch.testing.assert_close(view[0, 0], torch.tensor([[0, 0, 0], [0, 0.00, 0.01],
                                                         [0, 0.05, 0.06]]))
    assert view[0, 1].tolist() == [[1, 1, 1], [1, 0, 0], [1, 0, 0]]
    assert view[0, 2].tolist() == [[0, 0, 0], [0, 0, 0], [0, 0, 1]]  # agent 1 at (+1, +1)
    assert view[1, 2].tolist() == [[1, 0, 0], [0, 0, 0], [0, 0, 0]]  # agent 0 at (-1, -1)
    assert view[2, 2].sum() == 0  # agent 2 has no links
    assert view[1, 0, 1, 1].item() == pytest.approx(0.06)  # its own cell (1, 1)


def test_local_view_marks_obstacles_as_blocked_like_the_outside():
    z = torch.zeros(1, 1, 4, 5)
    free = torch.ones(4, 5, dtype=torch.bool)
    free[1, 2] = False  # the cell (2, 1), right of the agent
    view = local_view(pos((1, 1)), z, torch.zeros(1, 1, 1, dtype=torch.bool), radius=1,
                      free=free)[0, 0]
    assert view[1].tolist() == [[0, 0, 0], [0, 0, 1], [0, 0, 0]]
    view = local_view(pos((0, 1)), z, torch.zeros(1, 1, 1, dtype=torch.bool), radius=1,
                      free=free)[0, 0]
    assert view[1].tolist() == [[1, 0, 0], [1, 0, 0], [1, 0, 0]]  # (2, 1) is out of reach


def test_coarse_view_pools_marks_own_block_and_counts_mates():
    z = torch.zeros(1, 2, 4, 6)
    z[0, 0, :2, :3] = 1.0  # agent 0 knows the lower-left block fully
    position = pos((5, 0), (0, 3))
    adjacency = torch.tensor([[[False, True], [True, False]]])
    view = coarse_view(position, z, adjacency, size=2)[0]  # [N, 3, 2, 2], rows = y blocks
    assert view[0, 0].tolist() == [[1.0, 0.0], [0.0, 0.0]]
    assert view[0, 1].tolist() == [[0, 1], [0, 0]]  # (5, 0): x block 1, y block 0
    assert view[0, 2].tolist() == [[0, 0], [1, 0]]  # its mate (0, 3): x block 0, y block 1
    assert view[1, 1].tolist() == [[0, 0], [1, 0]] and view[1, 2].tolist() == [[0, 1], [0, 0]]


def test_views_do_not_depend_on_n_and_the_env_outputs_them():
    for n in (2, 5):
        env = CoverageEnv(num_envs=2, n_agents=n, view_radius=2, coarse_size=3, seed=0)
        td = env.rand_step(env.reset())["next"]
        assert td["agents", "local_view"].shape == (2, n, 3, 5, 5)
        assert td["agents", "coarse_view"].shape == (2, n, 3, 3, 3)
        assert td["agents", "coarse_view"][:, :, 1].sum((-1, -2)).eq(1).all()


def test_last_move_hands_back_each_agents_previous_move_and_holds_after_a_reset():
    """env.last_move: hold after a reset (in the reset envs only), then the move each agent
    was given on the step before, in rollouts too."""
    env = CoverageEnv(num_envs=3, n_agents=2, last_move=True, seed=0, compile=False)
    check_env_specs(env)
    td = env.reset()
    assert td["agents", "last_move"].eq(4).all()
    action = torch.tensor([[0, 2], [3, 1], [4, 4]])
    td = env.step(td.set(("agents", "action"), action))["next"]
    assert torch.equal(td["agents", "last_move"], action)
    td = env.reset(td.set("_reset", torch.tensor([[True], [False], [False]])))
    assert td["agents", "last_move"].tolist() == [[4, 4], [3, 1], [4, 4]]
    data = env.rollout(6, break_when_any_done=False)
    assert torch.equal(data["next", "agents", "last_move"], data["agents", "action"])
    assert torch.equal(data["agents", "last_move"][:, 1:], data["agents", "action"][:, :-1])
    assert "last_move" not in CoverageEnv(num_envs=1).observation_spec["agents"].keys()
