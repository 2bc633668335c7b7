"""Agents that fail mid-mission: hand-worked cases on tiny grids, the draw of failure times,
the defaults unchanged, and the controllers and evaluation around them."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import step_mdp

from covrl.envs import CoverageEnv, graph, physics, rewards
from covrl.envs.shield import action_mask, rng_links

NORTH, SOUTH, EAST, WEST, HOLD = range(5)
# 6 x 3 cells, sensing 1 m (the 4-neighbourhood), links of one cell only
LINE = dict(n_agents=3, grid_size=(6, 3), sensing_radius=1.0, comm_range=1.0, max_steps=10,
            compile=False)


def reset(env, position, failure_step):
    td = TensorDict({("agents", "position"): torch.tensor([position]),
                     ("agents", "failure_step"): torch.tensor([failure_step])}, batch_size=[1])
    return env.reset(td)


def act(env, td, actions):
    return env.step(td.set(("agents", "action"), torch.tensor([actions])))


def test_a_failed_agent_holds_senses_nothing_and_leaves_the_graph():
    env = CoverageEnv(**LINE)
    td = reset(env, [(0, 1), (1, 1), (2, 1)], [-1, 2, -1])  # the middle one fails at step 2
    td = act(env, td, [HOLD, HOLD, HOLD])
    nxt = td["next"]
    assert nxt["agents", "alive"][0, :, 0].tolist() == [True, True, True]
    assert nxt["connected"].item() and nxt["n_clusters"].item() == 1
    before = nxt["agents", "awareness"][0].clone()
    visit_before = env.state.last_visit[0].clone()

    td = act(env, step_mdp(td), [HOLD, EAST, HOLD])  # step 2: its move is not made
    nxt = td["next"]
    assert nxt["agents", "alive"][0, :, 0].tolist() == [True, False, True]
    assert nxt["agents", "position"][0].tolist() == [[0, 1], [1, 1], [2, 1]]
    # the two ends are 2 cells apart with R = 1: two clusters, lambda_2 = 0
    assert not nxt["connected"].item() and nxt["n_clusters"].item() == 2
    assert nxt["lambda2"].item() == 0.0
    # its maps are frozen, to the bit; the others' go on decaying and sensing
    torch.testing.assert_close(nxt["agents", "awareness"][0, 1], before[1], rtol=0, atol=0)
    assert torch.equal(env.state.last_visit[0, 1], visit_before[1])
    assert not torch.equal(nxt["agents", "awareness"][0, 0], before[0])
    # it gets no reward, and agent 0 no longer gains from its disk: (1) alone, by hand
    assert nxt["agents", "reward"][0, 1].item() == 0.0
    assert all(nxt["agents", "info", k][0, 1].item() == 0.0 for k in rewards.REWARD_TERMS)
    z0 = before[0]
    own = physics.sense(torch.tensor([[[0, 1]]]), 6, 3, (1,))[0, 0]
    expected = (0.9 * z0 + own.float()).clamp_min(torch.finfo(torch.float32).tiny)
    torch.testing.assert_close(nxt["agents", "awareness"][0, 0], expected)


def test_lambda2_and_clusters_are_over_the_working_agents():
    adjacency = graph.comm_graph(torch.tensor([[[0, 0], [1, 0], [5, 2]]]), 1)
    working = torch.tensor([[True, True, False]])
    g = graph.graph(torch.tensor([[[0, 0], [1, 0], [5, 2]]]), 1, working)
    assert g.connected.item()  # the far agent has failed: the two others are the team
    assert graph.n_clusters(g.reach, working).item() == 1
    assert graph.fiedler(g.adjacency, g.connected, working).item() == pytest.approx(2.0)
    assert graph.n_clusters(graph.reachability(adjacency)).item() == 2  # all three count: 2
    lone = torch.tensor([[True, False, False]])
    g = graph.graph(torch.tensor([[[0, 0], [1, 0], [5, 2]]]), 1, lone)
    assert g.connected.item() and graph.fiedler(g.adjacency, g.connected, lone).item() == 0.0
    none = torch.zeros(1, 3, dtype=torch.bool)
    assert graph.n_clusters(graph.graph(torch.zeros(1, 3, 2, dtype=torch.long), 1, none).reach,
                          none).item() == 0


def test_the_shield_ignores_failed_agents_and_holds_them():
    position = torch.tensor([[[0, 0], [4, 0], [2, 0]]])  # agent 2 witnesses the 0-1 link
    assert not rng_links(position, 16)[0, 0, 1]
    working = torch.tensor([[True, True, False]])
    assert rng_links(position, 16, working)[0, 0, 1]  # a failed agent witnesses nothing
    mask = action_mask(position, 6, 3, 16, working)[0]
    assert mask[2].tolist() == [False, False, False, False, True]  # only hold
    assert not mask[0, NORTH] and mask[0, EAST]  # the 0-1 link is tight now
    assert action_mask(position, 6, 3, 16)[0, 0, NORTH]  # with agent 2 it was not a link


def test_without_failures_nothing_changes():
    env = CoverageEnv(num_envs=4, seed=2, n_agents=4, shield=True, compile=False)
    same = CoverageEnv(num_envs=4, seed=2, n_agents=4, shield=True, compile=False)
    td, td2 = env.reset(), same.reset(TensorDict({("agents", "failure_step"): torch.full(
        (4, 4), -1)}, batch_size=[4]))
    g = torch.Generator().manual_seed(0)
    for _ in range(20):
        a = torch.randint(5, (4, 4), generator=g)
        td, td2 = (step_mdp(e.step(t.set(("agents", "action"), a)))
                   for e, t in ((env, td), (same, td2)))
        assert (td == td2.exclude(("agents", "failure_step"))).all()
        assert td["agents", "alive"].all()


def test_failure_prob_draws_geometric_failure_steps_after_the_positions():
    p = 0.1
    env = CoverageEnv(num_envs=4000, seed=4, failure_prob=p, compile=False)
    plain = CoverageEnv(num_envs=4000, seed=4, compile=False)
    td = env.reset()
    assert torch.equal(td["agents", "position"], plain.reset()["agents", "position"])
    first = env.state.failure_step.float()
    assert (first >= 1).all()
    assert first.mean().item() == pytest.approx(1 / p, rel=0.03)  # E[T] = 1/p
    assert (first == 1).float().mean().item() == pytest.approx(p, abs=0.01)
    certain = CoverageEnv(num_envs=2, failure_prob=1.0, compile=False)
    td = certain.reset()
    nxt = certain.step(td.set(("agents", "action"), torch.zeros(2, 4, dtype=torch.long)))["next"]
    assert not nxt["agents", "alive"].any() and (nxt["n_clusters"] == 0).all()
    assert torch.equal(nxt["agents", "position"], td["agents", "position"])


def test_failures_compile_to_the_eager_numbers():
    kw = dict(num_envs=6, seed=1, n_agents=4, comm_range=5.0, shield=True, failure_prob=0.05)
    eager, fast = CoverageEnv(compile=False, **kw), CoverageEnv(compile=True, **kw)
    td, td2 = eager.reset(), fast.reset()
    g = torch.Generator().manual_seed(3)
    for _ in range(30):
        a = torch.randint(5, (6, 4), generator=g)
        td, td2 = (step_mdp(e.step(t.set(("agents", "action"), a)))
                   for e, t in ((eager, td), (fast, td2)))
    assert not td["agents", "alive"].all()  # some failed on the way
    assert torch.equal(td["agents", "alive"], td2["agents", "alive"])
    assert torch.equal(td["agents", "position"], td2["agents", "position"])
    torch.testing.assert_close(td["agents", "awareness"], td2["agents", "awareness"])


@pytest.mark.parametrize("bad", [torch.zeros(1, 2, dtype=torch.long),
                                 torch.zeros(1, 3), torch.full((1, 3), -2)])
def test_bad_failure_steps_are_refused(bad):
    env = CoverageEnv(**LINE)
    with pytest.raises(ValueError, match="failure_step"):
        env.reset(TensorDict({("agents", "failure_step"): bad}, batch_size=[1]))


@pytest.mark.parametrize("p", [-0.1, 1.5])
def test_a_bad_failure_prob_is_refused(p):
    with pytest.raises(ValueError, match="failure_prob"):
        CoverageEnv(failure_prob=p)


def test_the_evaluation_scores_the_best_working_agent_before_and_after_the_failure():
    from covrl.evaluation.rollout import summarise

    # 1 episode, 4 steps, 2 agents; agent 1 (the better map) fails at step 3
    alive = torch.tensor([[[True, True], [True, True], [True, False], [True, False]]])
    stats = {"z_mean": torch.tensor([[[0.1, 0.5], [0.2, 0.6], [0.4, 0.6], [0.6, 0.6]]]),
             "z_final": torch.tensor([[[0.3, 0.9], [0.8, 0.1]]]),
             "revisit_age": torch.ones(1, 2, 2), "alive": alive,
             "n_clusters": torch.ones(1, 4, dtype=torch.long), "lambda2": torch.zeros(1, 4),
             "collided": torch.zeros(1, 4, 2, dtype=torch.bool), "reward": torch.zeros(1, 4, 2)}
    result = summarise(stats, 2, free=torch.ones(2, dtype=torch.bool))
    assert result["per_episode"]["best_agent"] == [0]  # the only one still working
    assert result["mean_awareness"] == pytest.approx(0.325)
    assert result["min_awareness"] == pytest.approx(0.3)
    assert result["awareness_before_failure"] == pytest.approx(0.15)
    assert result["awareness_after_failure"] == pytest.approx(0.5)
    assert result["failed_agents"] == 1.0
    assert result["connectivity_score"] == 100.0  # one working agent is a connected team


def test_the_failure_schedule_fails_k_agents_at_the_step():
    from covrl.evaluation.rollout import failure_schedule

    plan = failure_schedule(50, 6, 2, 250, seed=3)
    assert ((plan == 250).sum(-1) == 2).all() and ((plan == -1).sum(-1) == 4).all()
    assert len({tuple(row.tolist()) for row in plan}) > 5  # which agents varies by episode
    assert torch.equal(plan, failure_schedule(50, 6, 2, 250, seed=3))
    with pytest.raises(ValueError, match="eval.failures"):
        failure_schedule(5, 6, 7, 250, seed=0)
    with pytest.raises(ValueError, match="eval.failure_step"):
        failure_schedule(5, 6, 1, -3, seed=0)


@pytest.mark.parametrize("name", ["greedy", "formation"])
def test_the_connected_baselines_keep_the_working_agents_connected(name):
    from covrl.baselines import BASELINES

    kw = dict(num_envs=4, seed=0, n_agents=4, grid_size=(16, 16), sensing_radius=2.0,
              comm_range=4.0, collision_resolution=False, compile=False)
    env = CoverageEnv(**kw)
    policy = BASELINES[name].build(env)
    fail = torch.tensor([[10, -1, -1, -1]]).expand(4, 4)  # the leader (agent 0) fails
    td = env.reset(TensorDict({("agents", "failure_step"): fail}, batch_size=[4]))
    for k in range(60):
        td = env.step(policy(td))
        nxt = td["next"]
        if k >= 9:
            assert not nxt["agents", "alive"][:, 0].any()
        if k == 12:
            still = nxt["agents", "position"].clone()
        td = step_mdp(td)
    assert nxt["connected"].all()  # over the three working agents, from a connected start
    assert (nxt["agents", "position"][:, 1:] != still[:, 1:]).any()  # they went on working


def test_a_frame_draws_a_failed_agent_grey_without_its_disk():
    from covrl.envs.render import FrameRenderer

    env = CoverageEnv(**LINE)
    td = reset(env, [(0, 1), (1, 1), (2, 1)], [-1, 0, -1])  # agent 1 never works
    with FrameRenderer(env) as renderer:
        frame = renderer.draw(td)
        assert frame.shape[-1] == 3
        assert not renderer.disks[1].get_visible() and renderer.disks[0].get_visible()
        colours = renderer.markers.get_facecolors()[:, :3].round(2).tolist()
        assert colours[1] == [0.55, 0.55, 0.55] and colours[0] == [0.0, 0.0, 0.0]
