"""CoverageEnv through TorchRL: specs, the reference oracle, invariants, bad input, seeds."""

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs, step_mdp

from covrl.envs import CoverageEnv, physics
from covrl.envs.reference import ReferenceCoverage

SMALL = dict(grid_size=(6, 5), sensing_radius=1.5, comm_range=2.0)


@pytest.mark.parametrize("n_agents", [1, 2, 4, 6])
@pytest.mark.parametrize("num_envs", [1, 3, 8])
def test_check_env_specs(n_agents, num_envs):
    env = CoverageEnv(num_envs=num_envs, n_agents=n_agents, max_steps=7, seed=0)
    check_env_specs(env)


@pytest.mark.parametrize("maps", [(), ("observation",), ("awareness", "z")])
def test_an_env_writing_fewer_maps_has_their_specs_and_the_same_numbers(maps):
    """``maps`` drops per-cell outputs from the specs and the step; what is left is what the
    env with every map gives, step for step."""
    full = CoverageEnv(num_envs=3, n_agents=3, max_steps=7, seed=1, **SMALL)
    fewer = CoverageEnv(num_envs=3, n_agents=3, max_steps=7, seed=1, maps=maps, **SMALL)
    check_env_specs(CoverageEnv(num_envs=3, n_agents=3, max_steps=7, maps=maps, **SMALL))
    dropped = {("agents", k) for k in ("observation", "z", "awareness") if k not in maps}
    assert not dropped & set(fewer.observation_spec.keys(True, True))
    td_full, td_fewer = full.reset(), fewer.reset()
    for t in range(10):  # past a reset
        action = torch.randint(0, 5, (3, 3), generator=torch.Generator().manual_seed(t))
        td_full = full.step_and_maybe_reset(td_full.set(("agents", "action"), action))[0]
        td_fewer = fewer.step_and_maybe_reset(td_fewer.set(("agents", "action"), action))[0]
        keys = set(td_fewer.keys(True, True))
        assert keys == set(td_full.keys(True, True)) - dropped - {("next", *k) for k in dropped}
        for key in keys:
            assert torch.equal(td_fewer[key], td_full[key]), key
        td_full, td_fewer = step_mdp(td_full), step_mdp(td_fewer)


def test_keys_shapes_and_dtypes():
    env = CoverageEnv(num_envs=3, n_agents=4, grid_size=(7, 5), seed=0)
    td = env.rand_step(env.reset())
    nxt = td["next"]
    assert nxt["agents", "observation"].shape == (3, 4, 2 + 35)
    assert nxt["agents", "observation"].dtype == torch.float32
    assert nxt["agents", "awareness"].shape == (3, 4, 5, 7)
    assert nxt["agents", "position"].dtype == torch.int64
    assert nxt["agents", "reward"].shape == (3, 4, 1)
    info = nxt["agents", "info"]
    assert sorted(info.keys()) == sorted(
        ["awareness_gain", "exploration", "connectivity", "boundary", "collision",
         "awareness"])
    total = sum(info[k] for k in info.keys())
    assert torch.allclose(total, nxt["agents", "reward"])
    for key, dtype in (("lambda2", torch.float32), ("connected", torch.bool),
                       ("n_clusters", torch.int64), ("done", torch.bool),
                       ("terminated", torch.bool), ("truncated", torch.bool)):
        assert nxt[key].shape == (3, 1) and nxt[key].dtype == dtype
    assert td["agents", "action"].shape == (3, 4)


CONFIGS = [
    dict(n_agents=3, **SMALL),
    dict(n_agents=4, grid_size=(8, 8), sensing_radius=2.0, comm_range=3.0,
         consensus="component"),
    dict(n_agents=6, grid_size=(5, 4), sensing_radius=1.0, comm_range=1.5,
         collision_resolution=False, init="uniform"),
    dict(n_agents=2, grid_size=(10, 7), sensing_radius=3.0, comm_range=4.0, h_T=3,
         cell_size=0.5, alpha=0.3, beta=2.0),
    dict(n_agents=5, grid_size=(4, 3), sensing_radius=1.0, comm_range=0.0, init="uniform",
         collision_distance=1.5),
    dict(n_agents=3, grid_size=(9, 7), sensing_radius=[1.0, 2.5, 0.5], beta=[1.0, 0.4, 2.5],
         comm_range=4.0),  # a heterogeneous team: sigma_i and beta_i of (2)
    dict(n_agents=3, grid_size=(6, 5), sensing_radius=1.5, comm_range=2.5, reward="awareness",
         h_Z=7.0),  # the awareness level in place of (8a), (8b)
    dict(n_agents=3, grid_size=(7, 6), sensing_radius=[1.0, 2.0, 1.5], beta=[1.0, 0.4, 2.5],
         comm_range=2.5,  # sigma_i, beta_i and alpha_l together
         alpha=[[0.05 + 0.02 * (x + 7 * y) for x in range(7)] for y in range(6)]),
    dict(n_agents=4, grid_size=(7, 6), sensing_radius=1.5, comm_range=3.0, reward="awareness",
         obstacles=[[x == 3 and y != 2 for x in range(7)] for y in range(6)]),
    dict(n_agents=2, grid_size=(5, 4), sensing_radius=1.0, comm_range=2.0,
         alpha=[[0.05 + 0.04 * (x + 5 * y) for x in range(5)] for y in range(4)]),  # alpha_l
    dict(n_agents=4, grid_size=(7, 6), sensing_radius=1.5, comm_range=3.0,  # obstacles
         obstacles=[[x == 3 and y != 2 for x in range(7)] for y in range(6)]),
    dict(n_agents=4, grid_size=(8, 7), sensing_radius=[1.0, 2.5, 1.5, 2.0], comm_range=3.0,
         cell_size=0.5, reward="awareness"),  # sigma_i, mu = 0.5 m
]


SWARMS = [  # many links an agent: the neighbour lists (covrl.envs.physics.links) at length
    dict(n_agents=32, grid_size=(12, 10), sensing_radius=1.5, comm_range=3.0),
    dict(n_agents=64, grid_size=(14, 12), sensing_radius=2.0, comm_range=2.5,
         collision_resolution=False, init="uniform", beta=[0.5 + 0.02 * i for i in range(64)]),
]


@pytest.mark.parametrize("config, b, steps", [*((c, 3, 30) for c in CONFIGS),
                                              *((c, 2, 20) for c in SWARMS)])
def test_equals_the_reference_loop(config, b, steps):
    env = CoverageEnv(num_envs=b, max_steps=steps, seed=1, **config)
    td = env.reset()
    ref = ReferenceCoverage(env.params, td["agents", "position"].numpy())
    g = torch.Generator().manual_seed(0)
    for _ in range(steps):
        td["agents", "action"] = torch.randint(0, 5, (b, config["n_agents"]), generator=g)
        td = env.step(td)
        out = ref.step(td["agents", "action"].numpy())
        nxt = td["next"]
        np.testing.assert_array_equal(nxt["agents", "position"].numpy(), ref.pos)
        np.testing.assert_allclose(nxt["agents", "awareness"].numpy(), ref.zeta,
                                   rtol=1e-5, atol=1e-6)
        for e in range(b):
            np.testing.assert_allclose(nxt["agents", "reward"][e, :, 0].numpy(),
                                       out[e]["reward"], rtol=1e-4, atol=1e-3)
            assert nxt["n_clusters"][e, 0].item() == out[e]["n_clusters"]
            assert nxt["connected"][e, 0].item() == out[e]["connected"]
            assert nxt["lambda2"][e, 0].item() == pytest.approx(out[e]["lambda2"], abs=1e-4)
            assert nxt["truncated"][e, 0].item() == out[e]["truncated"]
        td = step_mdp(td)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n_agents=st.integers(1, 6), width=st.integers(2, 9), height=st.integers(2, 9),
       sensing=st.floats(0.5, 4.0), comm=st.floats(0.0, 6.0), alpha=st.floats(0.05, 0.95),
       beta=st.floats(0.1, 3.0), consensus=st.sampled_from(["neighbors", "component"]),
       seed=st.integers(0, 2**16))
def test_invariants_hold_on_random_rollouts(n_agents, width, height, sensing, comm, alpha,
                                            beta, consensus, seed):
    n_agents = min(n_agents, width * height)
    env = CoverageEnv(num_envs=4, n_agents=n_agents, grid_size=(width, height),
                      sensing_radius=sensing, comm_range=comm, alpha=alpha, beta=beta,
                      consensus=consensus, init="uniform", max_steps=25, seed=seed)
    torch.manual_seed(seed)
    data = env.rollout(25)["next"]
    zeta = data["agents", "awareness"]
    assert (zeta > 0).all()  # (3), lower bound
    assert (zeta <= n_agents * beta / alpha * (1 + 1e-5)).all()  # (3), upper bound
    connected = data["connected"]
    if n_agents == 1:  # docs/model.md's lambda_2 of a single agent is 0, yet it is one cluster
        assert connected.all() and (data["lambda2"] == 0).all()
    else:
        assert torch.equal(connected, data["lambda2"] > 0)
    assert torch.equal(connected, data["n_clusters"] == 1)
    assert ((data["n_clusters"] >= 1) & (data["n_clusters"] <= n_agents)).all()
    if consensus == "component":  # connected agents hold equal maps
        maps = zeta[connected.squeeze(-1)]
        assert torch.equal(maps, maps[:, :1].expand_as(maps))


def test_neighbour_consensus_spreads_one_hop_a_step():
    # a path 0 - 1 - 2 (R = 1 cell): after one step agent 0 has not yet heard of agent 2's
    # cell; with consensus="component" it has.
    start = torch.tensor([[[0, 0], [1, 0], [2, 0]]])
    hold = torch.full((1, 3), 4)
    maps = {}
    for consensus in ("neighbors", "component"):
        env = CoverageEnv(n_agents=3, grid_size=(8, 2), sensing_radius=0.5, comm_range=1.0,
                          consensus=consensus, collision_distance=0.0, seed=0)
        td = env.reset(TensorDict({("agents", "position"): start}, batch_size=[1]))
        td["agents", "action"] = hold
        maps[consensus] = env.step(td)["next", "agents", "awareness"][0]
    assert maps["neighbors"][0, 0, 2].item() == pytest.approx(0.009)
    assert maps["component"][0, 0, 2].item() == pytest.approx(1.009)


BAD = [
    (dict(n_agents=0), "n_agents"),
    (dict(n_agents=10, grid_size=(3, 3)), "n_agents"),
    (dict(grid_size=(1, 5)), "grid_size"),
    (dict(grid_size=(2048, 2048)), "grid_size"),
    (dict(cell_size=0.0), "cell_size"),
    (dict(sensing_radius=-1.0), "sensing_radius"),
    (dict(beta=0.0), "beta"),
    (dict(zeta0=0.0), "zeta0"),
    (dict(max_steps=0), "max_steps"),
    (dict(max_steps=2**24), "max_steps"),
    (dict(comm_range=-1.0), "comm_range"),
    (dict(alpha=0.0), "alpha"),
    (dict(alpha=1.0), "alpha"),
    (dict(init="random"), "init"),
    (dict(consensus="global"), "consensus"),
    (dict(comm_range=0.5, n_agents=2), "comm_range"),
    (dict(num_envs=0), "num_envs"),
    (dict(h_D=-1.0), "h_D"),
    (dict(maps=("observation", "zeta")), "maps"),
    (dict(maps="observation"), "maps"),
]


@pytest.mark.parametrize("kwargs, name", BAD)
def test_bad_construction_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        CoverageEnv(**kwargs)


def test_connected_init_is_fine_with_one_agent_or_uniform():
    CoverageEnv(n_agents=1, comm_range=0.0)
    CoverageEnv(n_agents=3, comm_range=0.0, init="uniform")


@pytest.mark.parametrize("action, message", [
    (torch.full((2, 3), 5), "0..4"),
    (torch.full((2, 3), -1), "0..4"),
    (torch.zeros(2, 2, dtype=torch.long), "shape"),
    (torch.zeros(2, 3, 5, dtype=torch.long), "shape"),
])
def test_bad_actions_raise(action, message):
    env = CoverageEnv(num_envs=2, n_agents=3, seed=0)
    env.reset()
    with pytest.raises(ValueError, match=message):
        env.step(TensorDict({("agents", "action"): action}, batch_size=[2]))


@pytest.mark.parametrize("start, message", [
    ([[[0, 0], [30, 0]]], "outside D"),
    ([[[0, -1], [3, 0]]], "outside D"),
    ([[[4, 4], [4, 4]]], "distinct"),
])
def test_bad_reset_positions_raise(start, message):
    env = CoverageEnv(n_agents=2, seed=0)
    with pytest.raises(ValueError, match=message):
        env.reset(TensorDict({("agents", "position"): torch.tensor(start)}, batch_size=[1]))


def test_reset_starts_at_given_positions_and_fresh_awareness():
    env = CoverageEnv(n_agents=2, seed=0)
    start = torch.tensor([[[3, 4], [5, 6]]])
    td = env.reset(TensorDict({("agents", "position"): start}, batch_size=[1]))
    assert torch.equal(td["agents", "position"], start)
    assert torch.all(td["agents", "awareness"] == 0.01)
    assert td["agents", "observation"][0, 0, :2].tolist() == pytest.approx([3 / 29, 4 / 29])


def test_connected_init_is_connected():
    env = CoverageEnv(num_envs=128, n_agents=6, comm_range=3.0, seed=0)
    assert env.reset()["connected"].all()


def test_seeds_reproduce_and_differ():
    def roll(seed):
        env = CoverageEnv(num_envs=2, n_agents=3, max_steps=10, seed=seed, **SMALL)
        torch.manual_seed(0)
        return env.rollout(10)

    a, b, c = roll(5), roll(5), roll(6)
    assert torch.equal(a["next", "agents", "awareness"], b["next", "agents", "awareness"])
    assert not torch.equal(a["agents", "position"][:, 0], c["agents", "position"][:, 0])
    env = CoverageEnv(num_envs=2, n_agents=3, seed=1, **SMALL)
    first = env.reset()["agents", "position"]
    env.set_seed(1)
    assert torch.equal(env.reset()["agents", "position"], first)


def test_partial_reset_leaves_other_envs_untouched():
    env = CoverageEnv(num_envs=3, n_agents=2, max_steps=50, seed=0, **SMALL)
    td = env.reset()
    for _ in range(5):
        td = step_mdp(env.rand_step(td))
    before = td.clone()
    td["_reset"] = torch.tensor([[False], [True], [False]])
    after = env.reset(td)
    for e in (0, 2):
        assert torch.equal(after["agents", "awareness"][e], before["agents", "awareness"][e])
        assert torch.equal(after["agents", "position"][e], before["agents", "position"][e])
    assert torch.all(after["agents", "awareness"][1] == 0.01)
    assert torch.equal(env.state.step, torch.tensor([5, 0, 5]))
    nxt = env.rand_step(after)["next"]
    assert not nxt["truncated"].any()


def test_episode_truncates_at_max_steps_through_torchrl():
    env = CoverageEnv(num_envs=2, n_agents=2, max_steps=6, seed=0, **SMALL)
    data = env.rollout(100)
    assert data.shape == (2, 6)
    assert data["next", "truncated"][:, -1].all() and not data["next", "terminated"].any()
    assert not data["next", "done"][:, :-1].any()


HETEROGENEOUS = dict(sensing_radius=[1.0, 2.0, 1.5], beta=[1.0, 0.5, 2.0],
                     alpha=[[0.05 + 0.02 * (x + 6 * y) for x in range(6)] for y in range(5)],
                     obstacles=[[x == 3 and y < 3 for x in range(6)] for y in range(5)])


MANY_LINKS = dict(n_agents=10, grid_size=(8, 7), sensing_radius=1.5, comm_range=3.0,
                  beta=[0.5 + 0.1 * i for i in range(10)])  # lists of length N - 1 compiled
SWARM = dict(n_agents=physics.FUSED_MAX_AGENTS + 2, grid_size=(9, 8), sensing_radius=1.5,
             comm_range=3.0)  # compiled: the links and the collision pass outside the graph


@pytest.mark.parametrize("options", [{}, HETEROGENEOUS, dict(HETEROGENEOUS, reward="awareness"),
                                     MANY_LINKS, SWARM],
                         ids=["paper", "sigma_i-beta_i-alpha_l-obstacles", "awareness", "N10",
                              "N18"])
def test_compiled_step_gives_the_eager_results(options):
    """The fast path (torch.compile of step_module.step: the sensing gain over the maps, the
    lists padded to N - 1; for N > 16 the link-dependent ops and the collision pass outside
    the compiled graph) against the eager one (the gain over the disks): positions exact,
    maps and rewards to float32 tolerance, over 20 random steps."""
    kwargs = {"num_envs": 3, "n_agents": 3, "seed": 0, **SMALL, **options}
    eager, compiled = CoverageEnv(**kwargs), CoverageEnv(**kwargs, compile=True)
    te, tc = eager.reset(), compiled.reset()
    g = torch.Generator().manual_seed(0)
    for _ in range(20):
        action = torch.randint(0, 5, (3, kwargs["n_agents"]), generator=g)
        te = eager.step(te.set(("agents", "action"), action))
        tc = compiled.step(tc.set(("agents", "action"), action))
        torch.testing.assert_close(tc["next", "agents", "reward"], te["next", "agents", "reward"],
                                   rtol=1e-5, atol=1e-4)
        te, tc = step_mdp(te), step_mdp(tc)
        assert torch.equal(te["agents", "position"], tc["agents", "position"])
        for key in (("agents", "z"), ("agents", "awareness"), "lambda2"):
            torch.testing.assert_close(tc[key], te[key], rtol=1e-5, atol=1e-6)
        assert torch.equal(te["n_clusters"], tc["n_clusters"])


def test_the_global_state_is_every_position_then_the_working_agents_freshest_map():
    """``global_state=True``: ``state`` = the normalised positions of all agents, then each
    cell's largest Z over the working agents, checked by hand on a 3 x 2 grid; the default env
    has no such key, and the other keys are unchanged."""
    from covrl.envs.observations import global_state
    # two agents on a 3 x 2 grid: positions (0, 0) and (2, 1), normalised by (W-1, H-1)
    z0, z1 = [0.1, 0.9, 0.2, 0.0, 0.5, 0.5], [0.3, 0.1, 0.2, 0.7, 0.0, 0.6]
    observation = torch.tensor([[[0.0, 0.0, *z0], [1.0, 1.0, *z1]]])
    both = torch.tensor([[True, True]])
    expected = [0.0, 0.0, 1.0, 1.0, 0.3, 0.9, 0.2, 0.7, 0.5, 0.6]
    assert torch.allclose(global_state(observation, both), torch.tensor([expected]))
    only_first = torch.tensor([[True, False]])  # agent 1 failed: its map is no longer the team's
    assert torch.allclose(global_state(observation, only_first),
                          torch.tensor([[0.0, 0.0, 1.0, 1.0, *z0]]))

    plain = CoverageEnv(num_envs=3, n_agents=3, max_steps=7, seed=1, **SMALL)
    stated = CoverageEnv(num_envs=3, n_agents=3, max_steps=7, seed=1, global_state=True, **SMALL)
    check_env_specs(stated)
    assert "state" not in plain.observation_spec.keys()
    td_plain, td = plain.reset(), stated.reset()
    for t in range(10):  # past a reset
        action = torch.randint(0, 5, (3, 3), generator=torch.Generator().manual_seed(t))
        td_plain = plain.step_and_maybe_reset(td_plain.set(("agents", "action"), action))[0]
        td = stated.step_and_maybe_reset(td.set(("agents", "action"), action))[0]
        for root in (td, td["next"]):
            state, agents = root["state"], root["agents"]
            assert state.shape == (3, 2 * 3 + 6 * 5)
            position = agents["position"].float() / torch.tensor([5.0, 4.0])
            assert torch.allclose(state[:, :6], position.flatten(1))
            assert torch.equal(state[:, 6:], agents["z"].flatten(2).amax(1))
        assert set(td.keys(True, True)) - set(td_plain.keys(True, True)) == {
            "state", ("next", "state")}
        td_plain, td = step_mdp(td_plain), step_mdp(td)
