"""The learning observations and the team reward, against hand-computed cases."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from covrl.envs import CoverageEnv
from covrl.envs import dynamics as dyn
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


def test_team_reward_pays_only_for_cells_stale_to_the_whole_component():
    # 4 x 3, sigma = 1 cell, R = 2 cells; agents at (0,0) and (2,0), linked. At k = 1 nothing
    # was seen before, so both rewards pay each agent for its own sensed cells (3 and 4).
    kw = dict(n_agents=2, grid_size=(4, 3), sensing_radius=1.0, comm_range=2.0)
    paper, team = dyn.CoverageParams(**kw), dyn.CoverageParams(**kw, reward="team")
    start = pos((0, 0), (2, 0))
    s_paper, s_team = dyn.initial_state(start, paper), dyn.initial_state(start, team)
    hold = torch.tensor([[HOLD, HOLD]])
    s_paper, out_p = dyn.step(s_paper, hold, paper)
    s_team, out_t = dyn.step(s_team, hold, team)
    assert out_p["exploration"][0].tolist() == out_t["exploration"][0].tolist() == [30.0, 40.0]
    # Agent 1 steps east (3 apart: unlinked) and sees (3, 1) for the first time.
    east = torch.tensor([[HOLD, 2]])
    s_paper, out_p = dyn.step(s_paper, east, paper)
    s_team, out_t = dyn.step(s_team, east, team)
    assert not out_t["connected"].item()
    # (3, 1) is new to everybody: paid under both rewards
    assert out_p["exploration"][0, 1].item() == out_t["exploration"][0, 1].item() == 10.0
    # the team gain is the change of the component's max map; for the lone agent 1, its own
    assert out_t["awareness_gain"][0, 1].item() == pytest.approx(
        out_p["awareness_gain"][0, 1].item(), rel=1e-5)


def test_team_gain_is_the_change_of_the_components_max_map():
    kw = dict(n_agents=2, grid_size=(4, 3), sensing_radius=1.0, comm_range=2.0, reward="team")
    p = dyn.CoverageParams(**kw)
    state = dyn.initial_state(pos((0, 0), (2, 0)), p)
    new, out = dyn.step(state, torch.tensor([[HOLD, HOLD]]), p)
    team_before = dyn.normalise(state.awareness).amax(1).sum()
    team_after = out["z"][0].amax(0).sum()
    expected = 2.0 * (team_after - team_before).item()  # h_A = 2; connected: one component
    assert out["awareness_gain"][0].tolist() == pytest.approx([expected, expected], rel=1e-5)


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
