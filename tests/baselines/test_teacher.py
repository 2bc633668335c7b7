"""The centralised rollout teacher: its candidates, its state, and that it improves on its
base where the look-ahead reaches the episode's end."""

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from covrl.baselines import BASELINES
from covrl.baselines.teacher import VALUE, RolloutTeacher, candidates, state_of
from covrl.config import compose_config, validate
from covrl.envs import CoverageEnv
from covrl.envs.coverage import env_kwargs
from covrl.envs.physics import CoverageState
from covrl.evaluation.rollout import evaluate
from covrl.learning.policy import RolloutPolicy, make_actor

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
                                               (dict(bases=["nobody"]), "bases"),
                                               (dict(momentum=-1.0), "momentum"),
                                               (dict(momentum=0.1), "last_move")])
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


def test_the_students_views_change_none_of_its_moves_or_values():
    """Its continuations leave out the student's views (outputs only): an env with them gets
    the moves and scores of one without."""
    plain = CoverageEnv(num_envs=3, n_agents=3, seed=4, **SMALL)
    viewed = CoverageEnv(num_envs=3, n_agents=3, seed=4, view_radius=2, coarse_size=3, **SMALL)
    sim, _ = RolloutTeacher(viewed, horizon=4, compile=False).simulator(6)
    assert "local_view" not in sim.observation_spec["agents"].keys()
    teachers = [RolloutTeacher(e, horizon=4, compile=False) for e in (plain, viewed)]
    tds = [e.reset() for e in (plain, viewed)]
    for _ in range(3):
        outs = [t(td.clone()) for t, td in zip(teachers, tds, strict=True)]
        for key in (("agents", "action"), ("agents", "teacher_value")):
            assert torch.equal(outs[0][key], outs[1][key])
        move = outs[0]["agents", "action"]
        tds = [step_mdp(e.step(td.set(("agents", "action"), move)))
               for e, td in zip((plain, viewed), tds, strict=True)]


def test_its_values_score_each_agents_moves_and_its_move_is_their_best():
    """``teacher_value [B, N, 5]``: the taken move is the best candidate's, so its deviating
    agent's value is the largest of all, and every agent's base move scores the same (it is
    the base's own joint move, whichever agent is said to deviate)."""
    env = CoverageEnv(num_envs=3, n_agents=3, seed=4, shield=True, **SMALL)
    teacher = RolloutTeacher(env, horizon=4, bases=["greedy"])
    td = env.reset()
    for _ in range(4):
        out = teacher(td.clone())
        value, move = out["agents", "teacher_value"], out["agents", "action"]
        own = BASELINES["greedy"].build(env)(td.clone())["agents", "action"]
        assert value.shape == (3, 3, 5)
        best = value.flatten(1).max(-1).values
        at_move = value.gather(-1, move.unsqueeze(-1))[..., 0]  # [B, N]
        assert torch.equal(at_move.max(-1).values, best)
        at_own = value.gather(-1, own.unsqueeze(-1))[..., 0]
        assert (at_own == at_own[:, :1]).all()
        td = step_mdp(env.step(out))


def test_it_scores_as_continuing_every_candidate_would():
    """Only the candidates it could take are continued past the first move, the base's own
    move once: its values are those of continuing all 5 N of them (``-inf`` where one breaks
    a connected team or the shield bars it), and its move is their best."""
    env = CoverageEnv(num_envs=3, n_agents=4, seed=6, shield=True, **{**SMALL,
                                                                    "comm_range": 2.0})
    teacher = RolloutTeacher(env, horizon=4, bases=["formation_tree"], compile=False)
    td = env.reset()
    pruned = 0
    for _ in range(4):
        own = teacher.bases[0](td.clone())["agents", "action"]
        moves = candidates(own)
        sim, bases = teacher.simulator(60)
        sim.state = CoverageState(*(None if x is None else x.repeat_interleave(20, 0)
                                    for x in state_of(td, env.params)))
        step = TensorDict({("agents", "action"): moves.reshape(60, 4)}, batch_size=[60])
        total = torch.zeros(60)
        for t in range(4):
            nxt = sim.step(step)["next"]
            total += nxt["agents", "mean_z"][..., 0].max(-1).values
            if t == 0:
                connected = nxt["connected"][:, 0]
            step = bases[0](nxt)
        legal = td["agents", "action_mask"].unsqueeze(1).expand(3, 20, 4, 5).gather(
            -1, moves.unsqueeze(-1))[..., 0].all(-1)
        ok = (connected.view(3, 20) | ~td["connected"]) & legal
        expected = total.view(3, 20).masked_fill(~ok, -float("inf")).view(3, 4, 5)
        out = teacher(td.clone())
        torch.testing.assert_close(out["agents", "teacher_value"], expected)
        pruned += int((~ok).sum())
        td = step_mdp(env.step(out))
    assert pruned > 0  # some candidates were left after their first move


def test_with_momentum_it_repeats_last_moves_at_least_as_often():
    """A momentum that outweighs any score: the teacher's move repeats at least as many last
    moves as the plain teacher's, which is one of its candidates."""
    env = CoverageEnv(num_envs=4, n_agents=3, seed=3, shield=True, last_move=True, **SMALL)
    plain = RolloutTeacher(env, horizon=3, bases=["greedy"])
    keen = RolloutTeacher(env, horizon=3, bases=["greedy"], momentum=1e4)
    td = env.reset()
    more = 0
    for _ in range(6):
        last = td["agents", "last_move"]
        ours = keen(td.clone())["agents", "action"]
        theirs = plain(td.clone())["agents", "action"]
        gap = (ours == last).sum(-1) - (theirs == last).sum(-1)
        assert (gap >= 0).all()
        more += int(gap.sum())
        td = step_mdp(env.step(td.set(("agents", "action"), theirs)))
    assert more > 0


def student_and_env(num_envs: int):
    """A small decentralised student (``model=gnn``, untrained) and an env with its inputs."""
    cfg = compose_config("config", ["recipe=student_soft_v1", "env.n_agents=3",
                                    "env.grid_size=[8,6]", "env.sensing_radius=1.5",
                                    "env.comm_range=3.0", "env.view_radius=2",
                                    "env.coarse_size=3", "env.max_steps=30",
                                    "env.collision_resolution=false", "env.compile=false",
                                    "model.hidden=16", "model.num_cells=[16]"])
    env = CoverageEnv(num_envs=num_envs, seed=5, maps=("z", "awareness"), **env_kwargs(cfg.env))
    torch.manual_seed(0)
    return cfg, env, RolloutPolicy(make_actor(env, cfg.model, "cpu"))


def test_on_the_student_as_its_base_it_keeps_more_awareness_than_the_student():
    """Base ``student``: the continuations run the student itself (on its own views: its
    own joint move scores alike for every agent, and otherwise than on greedy), and the
    teacher improves on it: over 4 episodes of 30 steps it keeps more awareness than the
    student alone (an untrained one: measured 0.8327 against 0.5830)."""
    cfg, env, student = student_and_env(4)
    teacher = RolloutTeacher(env, horizon=10, bases=["student"], student=student,
                             compile=False)
    assert "local_view" in teacher.simulator(4 * 15)[0].observation_spec["agents"].keys()
    td = env.reset()
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        own = student(td.clone())["agents", "action"]
        value = teacher(td.clone())[VALUE]
        on_greedy = RolloutTeacher(env, horizon=10, bases=["greedy"], compile=False)(
            td.clone())[VALUE]
    at_own = value.gather(-1, own.unsqueeze(-1))[..., 0]  # the student's own joint move
    assert (at_own == at_own[:, :1]).all() and not torch.equal(value, on_greedy)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        scores = []
        for policy in (student, teacher):
            td, total = env.reset(), 0.0
            for _ in range(30):
                td = env.step(policy(td.clone()) if policy is student else
                              td.set(("agents", "action"), policy(td.clone())[
                                  "agents", "action"]))
                total += float(td["next", "agents", "mean_z"][..., 0].max(-1).values.mean())
                td = step_mdp(td)
            scores.append(total / 30)
    assert scores[1] > scores[0] + 0.1


def test_the_student_base_needs_a_student_and_no_other_runs_rounds(tmp_path):
    _, env, _ = student_and_env(1)
    with pytest.raises(ValueError, match="only with a student"):
        RolloutTeacher(env, bases=["student"])
    (tmp_path / "round_0.pt").touch()
    cfg = compose_config("config", ["recipe=student_soft_v1", "train.teacher_bases=[student]",
                                    f"train.dagger_data=[{tmp_path}]"])
    with pytest.raises(ValueError, match="train.dagger_data"):
        validate(cfg)
