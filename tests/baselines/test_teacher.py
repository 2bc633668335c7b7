"""The centralised rollout teacher: its candidates, its state, and that it improves on its
base where the look-ahead reaches the episode's end."""

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs.utils import step_mdp

from covrl.baselines import BASELINES
from covrl.baselines.teacher import RolloutTeacher, candidates, state_of
from covrl.envs import CoverageEnv
from covrl.envs.coverage import env_kwargs
from covrl.evaluation.rollout import evaluate

SMALL = dict(grid_size=[8, 6], sensing_radius=1.5, comm_range=3.0, collision_resolution=False,
             compile=False)


def test_the_candidates_are_the_move_and_every_single_agent_change_of_it():
    move = torch.tensor([[4, 2, 0]])
    c = candidates(move)
    assert c.shape == (1, 15, 3)
    for i in range(3):
        for m in range(5):
            expected = move[0].clone()
            expected[i] = m
            assert torch.equal(c[0, 5 * i + m], expected)
    assert (c[0] == move[0]).all(-1).sum() == 3  # the base's own move, once per agent


def test_the_planning_state_steps_as_the_env_does():
    """From the state read off the tensordict, the pure step gives the env's next maps."""
    env = CoverageEnv(num_envs=2, n_agents=3, seed=0, **SMALL)
    td = env.reset()
    for _ in range(3):
        td = step_mdp(env.step(td.set(("agents", "action"), torch.randint(5, (2, 3)))))
    teacher = RolloutTeacher(env, horizon=1, bases=["greedy"])
    sim, _ = teacher.simulator(2)
    sim.state = state_of(td, env.params)
    action = torch.randint(5, (2, 3))
    ours = sim.step(TensorDict({("agents", "action"): action}, batch_size=[2]))["next"]
    real = env.step(td.set(("agents", "action"), action))["next"]
    for key in (("agents", "position"), ("agents", "z"), ("agents", "mean_z"), "connected"):
        torch.testing.assert_close(ours[key], real[key])


@pytest.mark.parametrize("base", ["greedy", "formation_tree"])
def test_on_one_base_it_keeps_more_awareness_than_the_base(base):
    """Rollout on one base, 4 episodes of 30 steps: the teacher's mean awareness is above its
    base's (measured 0.8732 against 0.8379 on greedy, 0.8033 against 0.7203 on
    formation_tree), and the shield keeps the team connected."""
    env_cfg = OmegaConf.create(dict(n_agents=3, max_steps=30, shield=True, **SMALL))
    eval_cfg = OmegaConf.create(dict(episodes=4, seed=5, sample=False,
                                     collision_resolution=False, gif=False, failures=0,
                                     failure_step=250))
    probe = CoverageEnv(num_envs=1, **env_kwargs(env_cfg))
    alone = evaluate(BASELINES[base].build(probe), env_cfg, eval_cfg, progress=False)
    taught = evaluate(RolloutTeacher(probe, horizon=10, bases=[base]), env_cfg, eval_cfg,
                      progress=False)
    assert taught["mean_awareness"] > alone["mean_awareness"] + 0.02
    assert taught["connectivity_score"] == 100.0


@pytest.mark.parametrize(("kwargs", "match"), [(dict(horizon=0), "horizon"),
                                               (dict(bases=[]), "bases"),
                                               (dict(bases=["teacher"]), "bases"),
                                               (dict(bases=["nobody"]), "bases")])
def test_bad_parameters_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RolloutTeacher(CoverageEnv(n_agents=2, **SMALL), **kwargs)


def test_a_failed_agent_stays_failed_in_the_plan_and_the_others_stay_connected():
    env = CoverageEnv(num_envs=2, n_agents=3, seed=1, **SMALL)
    teacher = RolloutTeacher(env, horizon=3)
    fail = torch.tensor([[4, -1, -1]]).expand(2, 3)  # the leader fails at step 4
    td = env.reset(TensorDict({("agents", "failure_step"): fail}, batch_size=[2]))
    for k in range(12):
        td = env.step(teacher(td))
        if k >= 3:
            state = state_of(td["next"], env.params)
            assert state.failure_step.tolist() == [[0, -1, -1]] * 2  # failed: never works again
        td = step_mdp(td)
    assert td["connected"].all()  # the two working agents, collision resolution off


def test_compiled_continuations_take_the_eager_teachers_moves():
    """From 64 candidate envs on the continuations are compiled (bases and step): the same
    moves as eager ones."""
    env = CoverageEnv(num_envs=4, n_agents=4, seed=2, **SMALL)  # 4 envs x 20 candidates
    compiled = RolloutTeacher(env, horizon=3, bases=["greedy"])
    eager = RolloutTeacher(env, horizon=3, bases=["greedy"], compile=False)
    sim, bases = compiled.simulator(80)
    assert sim.step_compiled and bases[0] is not compiled.bases[0]
    assert eager.simulator(80)[1][0] is eager.bases[0]
    td = env.reset()
    for _ in range(3):
        ours = compiled(td.clone())["agents", "action"]
        assert torch.equal(ours, eager(td.clone())["agents", "action"])
        td = step_mdp(env.step(td.set(("agents", "action"), ours)))
