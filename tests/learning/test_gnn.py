"""model=gnn, the decentralised student: what each agent's output may depend on, and one set
of weights for every N and grid."""

import pytest
import torch

from covrl.envs import CoverageEnv
from covrl.learning.models import network
from covrl.learning.models.gnn import fit_to
from covrl.learning.policy import make_actor

VIEWS = dict(view_radius=2, coarse_size=4, shield=True, compile=False)
GNN = ("model=gnn", "model.hidden=16", "model.num_cells=[16]")


def chain_inputs(n: int, seed: int = 0):
    """Agents on a line two cells apart (``comm_range=2``: a chain of links), random views."""
    g = torch.Generator().manual_seed(seed)
    local = torch.rand(1, n, 3, 5, 5, generator=g)
    coarse = torch.rand(1, n, 3, 4, 4, generator=g)
    position = torch.tensor([[[2 * i, 0] for i in range(n)]])
    return [local, coarse, position, torch.ones(1, n, 1, dtype=torch.bool)]


def student(cfg_of, n=5, rounds=2, grid=(12, 12), **env):
    cfg = cfg_of(*GNN, f"model.rounds={rounds}")
    e = CoverageEnv(n_agents=n, grid_size=grid, comm_range=2.0, **{**VIEWS, **env})
    torch.manual_seed(0)
    return network(e, cfg.model, 5, False, "cpu"), cfg


@pytest.mark.parametrize("rounds", [1, 2, 3])
def test_an_agent_more_than_k_links_away_does_not_change_the_output(rounds, cfg_of):
    net, _ = student(cfg_of, n=6, rounds=rounds)
    inputs = chain_inputs(6)
    base = net(*inputs)[0, 0]
    for far in range(1, 6):  # agent `far` is `far` links from agent 0
        changed = [x.clone() for x in inputs]
        changed[0][0, far] += 1.0  # its window
        changed[1][0, far] += 1.0  # and its coarse map
        moved = not torch.allclose(net(*changed)[0, 0], base)
        assert moved == (far <= rounds), far


def test_a_failed_agent_is_not_heard(cfg_of):
    net, _ = student(cfg_of, n=3, rounds=2)
    inputs = chain_inputs(3)
    inputs[3][0, 1] = False  # the middle agent fails: agent 0 has no links
    base = net(*inputs)[0, 0]
    for agent in (1, 2):
        changed = [x.clone() for x in inputs]
        changed[0][0, agent] += 1.0
        torch.testing.assert_close(net(*changed)[0, 0], base)


def test_relabelling_the_agents_relabels_the_outputs(cfg_of):
    net, _ = student(cfg_of, n=5)
    inputs = chain_inputs(5, seed=3)
    order = torch.tensor([3, 0, 4, 1, 2])
    torch.testing.assert_close(net(*(x[:, order] for x in inputs)), net(*inputs)[:, order],
                               rtol=1e-5, atol=1e-5)


def test_the_weights_are_the_same_for_any_team_and_grid(cfg_of):
    small, cfg = student(cfg_of, n=3, grid=(8, 8))
    large, _ = student(cfg_of, n=9, grid=(20, 14))
    shapes = {k: v.shape for k, v in small.state_dict().items()}
    assert shapes == {k: v.shape for k, v in large.state_dict().items()}
    large.load_state_dict(small.state_dict())
    env = CoverageEnv(num_envs=2, n_agents=9, grid_size=(20, 14), comm_range=2.0, **VIEWS)
    actor = make_actor(env, cfg.model, "cpu")
    actor[0].module.load_state_dict(small.state_dict())  # the actor's network, N = 3 weights
    assert actor(env.reset())["agents", "logits"].shape == (2, 9, 5)


def test_sigma_and_r_are_inputs(cfg_of):
    net, _ = student(cfg_of, n=3)
    inputs = chain_inputs(3)
    base = net(*inputs)
    fit_to(net.net, CoverageEnv(n_agents=3, grid_size=(12, 12), comm_range=2.0,
                                sensing_radius=4.0, **VIEWS))
    assert not torch.allclose(net(*inputs), base)


def test_the_last_move_is_an_input_of_the_agent_alone(cfg_of):
    """With ``last_move`` among the inputs, an agent's own previous move changes its output and
    a team-mate's more than ``rounds`` links away does not."""
    cfg = cfg_of(*GNN, "model.rounds=1",
                 "model.inputs=[last_move,local_view,coarse_view,position,alive]")
    env = CoverageEnv(n_agents=4, grid_size=(12, 12), comm_range=2.0, last_move=True, **VIEWS)
    torch.manual_seed(0)
    net = network(env, cfg.model, 5, False, "cpu")
    last = torch.zeros(1, 4, dtype=torch.long)
    inputs = chain_inputs(4)
    base = net(last, *inputs)[0, 0]
    for agent, heard in ((0, True), (1, True), (2, False)):
        changed = last.clone()
        changed[0, agent] = 3
        assert (not torch.allclose(net(changed, *inputs)[0, 0], base)) == heard, agent


@pytest.mark.parametrize("override, match", [
    ("model.share_params=false", "share_params"),
    ("model.inputs=[local_view,coarse_view]", "model.inputs"),
    ("model.inputs=[local_view,coarse_view,position,alive,observation]", "model.inputs"),
    ("model.inputs=[local_view,coarse_view,position,alive,alive]", "model.inputs"),
    ("model.rounds=-1", "model.rounds"),
])
def test_bad_student_settings_are_refused(override, match, cfg_of):
    cfg = cfg_of(*GNN, override)
    env = CoverageEnv(n_agents=2, **VIEWS)
    with pytest.raises(ValueError, match=match):
        make_actor(env, cfg.model, "cpu")
