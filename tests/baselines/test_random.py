"""The random baseline: uniform over the five actions, seeded, batched like the env."""

import pytest
import torch

from covrl.baselines.random import RandomBaseline
from covrl.envs import CoverageEnv
from covrl.envs.coverage import env_kwargs
from covrl.evaluation.rollout import evaluate


def draws(policy, env, calls):
    td = env.reset()
    return torch.stack([policy(td)["agents", "action"].clone() for _ in range(calls)])


def test_shape_dtype_and_range():
    env = CoverageEnv(num_envs=7, n_agents=3, grid_size=(5, 4), seed=0)
    action = RandomBaseline(env)(env.reset())["agents", "action"]
    assert action.shape == (7, 3) and action.dtype == torch.int64
    assert ((action >= 0) & (action <= 4)).all()
    module = RandomBaseline(env)
    assert module.in_keys == [("agents", "position")]
    assert module.out_keys == [("agents", "action")]


def test_covers_the_action_space_uniformly():
    env = CoverageEnv(num_envs=50, n_agents=4, grid_size=(5, 4), seed=0)
    counts = torch.bincount(draws(RandomBaseline(env, seed=3), env, 25).flatten(), minlength=5)
    assert counts.numel() == 5 and counts.sum() == 5000
    # 5000 draws: each share is 0.2 +- 0.0057 (1 sd); 0.03 is more than 5 sd.
    assert ((counts / 5000 - 0.2).abs() < 0.03).all(), counts


def test_seeded_and_independent_of_the_global_generator():
    env = CoverageEnv(num_envs=4, n_agents=3, grid_size=(5, 4), seed=0)
    before = torch.get_rng_state()
    first = draws(RandomBaseline(env, seed=11), env, 5)
    assert torch.equal(torch.get_rng_state(), before)
    torch.manual_seed(123)  # the global generator has no say
    assert torch.equal(draws(RandomBaseline(env, seed=11), env, 5), first)
    assert not torch.equal(draws(RandomBaseline(env, seed=12), env, 5), first)


def test_evaluate_accepts_it_and_reproduces(tiny_cfgs):
    env_cfg, eval_cfg = tiny_cfgs
    probe = CoverageEnv(**env_kwargs(env_cfg))
    one = evaluate(RandomBaseline(probe, seed=5), env_cfg, eval_cfg, progress=False)
    two = evaluate(RandomBaseline(probe, seed=5), env_cfg, eval_cfg, progress=False)
    assert 0 < one["mean_awareness"] < 1 and 0 <= one["connectivity_score"] <= 100
    assert one["mean_awareness"] == pytest.approx(two["mean_awareness"], abs=0)
    assert one["per_episode"] == two["per_episode"]
