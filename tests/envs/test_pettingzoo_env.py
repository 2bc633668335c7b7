"""The PettingZoo face of one coverage env: the API test, seeding, and the batched env's
numbers exactly."""

import numpy as np
import pytest
import torch

pytest.importorskip("pettingzoo")
from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402

from covrl.envs import CoverageEnv, CoverageParallelEnv  # noqa: E402

SMALL = dict(grid_size=(6, 5), sensing_radius=1.5, comm_range=2.0, n_agents=3, max_steps=20)


def test_it_passes_pettingzoos_parallel_api_test():
    parallel_api_test(CoverageParallelEnv(seed=0, **SMALL), num_cycles=100)


def test_it_passes_pettingzoos_seed_test():
    parallel_seed_test(lambda: CoverageParallelEnv(**SMALL))


def test_it_gives_the_batched_envs_numbers():
    env, batched = CoverageParallelEnv(seed=5, **SMALL), CoverageEnv(seed=5, **SMALL)
    obs, _ = env.reset()
    td = batched.reset()
    assert env.possible_agents == ["agent_0", "agent_1", "agent_2"]
    g = torch.Generator().manual_seed(0)
    for _ in range(SMALL["max_steps"]):
        action = torch.randint(0, 5, (1, 3), generator=g)
        obs, rewards, terminated, truncated, infos = env.step(
            {f"agent_{i}": int(a) for i, a in enumerate(action[0])})
        td = batched.step(td.set(("agents", "action"), action))["next"]
        for i, agent in enumerate(env.possible_agents):
            np.testing.assert_array_equal(obs[agent], td["agents", "observation"][0, i].numpy())
            assert rewards[agent] == td["agents", "reward"][0, i, 0].item()
            assert infos[agent]["connected"] == td["connected"].item()
            assert infos[agent]["exploration"] == td["agents", "info", "exploration"][0, i, 0]
        assert not any(terminated.values())
    assert all(truncated.values()) and env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_a_missing_agent_holds_and_an_unknown_one_is_refused():
    env = CoverageParallelEnv(seed=1, **SMALL)
    env.reset()
    before = env.env.state.position.clone()
    env.step({})
    assert torch.equal(env.env.state.position, before)  # everyone held (no collisions)
    with pytest.raises(ValueError, match="agent_7"):
        env.step({"agent_7": 0})


def test_rgb_frames():
    env = CoverageParallelEnv(render_mode="rgb_array", seed=0, **SMALL)
    env.reset()
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[-1] == 3
    env.close()
    with pytest.raises(ValueError, match="render_mode"):
        CoverageParallelEnv(render_mode="human", **SMALL)


def test_failing_agents_terminate_and_leave_and_the_api_test_still_passes():
    parallel_api_test(CoverageParallelEnv(seed=1, failure_prob=0.05, **SMALL), num_cycles=100)
    env = CoverageParallelEnv(seed=1, failure_prob=0.2, **SMALL)
    env.reset()
    gone = set()
    while env.agents:
        _, rewards, terminated, _, _ = env.step({a: 4 for a in env.agents})
        assert set(rewards) & gone == set()  # a failed agent reports nothing more
        gone |= {a for a, t in terminated.items() if t}
        assert set(env.agents) & gone == set()
    assert gone  # with p = 0.2 over 20 steps some agent failed


def test_a_torchrl_policy_drives_it_as_it_drives_the_batched_env():
    from covrl.baselines import BASELINES

    env, batched = CoverageParallelEnv(seed=3, **SMALL), CoverageEnv(seed=3, **SMALL)
    greedy = BASELINES["greedy"].build(batched)
    env.reset()
    td = batched.reset()
    for _ in range(8):
        env.step(env.act(greedy))
        td = batched.step(greedy(td))["next"]
    assert torch.equal(env.env.state.position, batched.state.position)


def test_a_student_drives_it_with_allowed_moves(cfg_of):
    from covrl.learning.policy import RolloutPolicy, make_actor

    options = dict(SMALL, view_radius=1, coarse_size=3, shield=True)
    env = CoverageParallelEnv(seed=0, **options)
    model = cfg_of("model=gnn", "model.hidden=8", "model.num_cells=[8]").model
    policy = RolloutPolicy(make_actor(env.env, model, "cpu"))
    env.reset()
    for _ in range(5):
        moves = env.act(policy)
        mask = env._td["agents", "action_mask"][0]
        assert all(mask[int(a.split("_")[1]), m] for a, m in moves.items())
        env.step(moves)
    with pytest.raises(RuntimeError, match="reset"):
        CoverageParallelEnv(**SMALL).act(policy)
