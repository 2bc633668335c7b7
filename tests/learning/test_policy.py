"""Actors and critics: the inputs they read, the shield's mask, independence of N."""

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from covrl.envs import CoverageEnv
from covrl.learning.algorithms import make_critic, make_optimizer
from covrl.learning.models.mlp import AgentMLP
from covrl.learning.policy import (
    BAR,
    LAST_MOVE,
    PRIOR_ACTION,
    ROLLOUT_PRIOR,
    NoReversal,
    ResidualLogits,
    RolloutPolicy,
    make_actor,
)

VIEWS = dict(grid_size=(8, 8), sensing_radius=1.5, comm_range=2.0, view_radius=2,
             coarse_size=4)
VIEW_INPUTS = ("model.inputs=[local_view,coarse_view]",)


def test_the_shielded_actor_samples_only_allowed_moves(cfg_of):
    model = cfg_of("recipe=shield_shared_v1", *VIEW_INPUTS).model
    env = CoverageEnv(num_envs=64, n_agents=4, shield=True, seed=0, compile=False, **VIEWS)
    actor = make_actor(env, model, "cpu")
    td = env.reset()
    assert not td["agents", "action_mask"].all()  # some moves are masked at the start
    for mode in (ExplorationType.RANDOM, ExplorationType.DETERMINISTIC):
        with set_exploration_type(mode), torch.no_grad():
            action = actor(td.clone())["agents", "action"]
        allowed = td["agents", "action_mask"].gather(-1, action.unsqueeze(-1))
        assert allowed.all(), mode


def test_inputs_are_flattened_and_concatenated(cfg_of):
    model = cfg_of("recipe=shield_shared_v1", *VIEW_INPUTS).model
    env = CoverageEnv(num_envs=3, n_agents=2, **VIEWS)
    critic = make_critic(env, model, cfg_of().algo, "cpu")
    td = env.reset()
    keys = set(td.keys(True, True))
    td = critic(td)
    first = next(m for m in critic.modules() if isinstance(m, AgentMLP)).weights[0]
    assert first.shape[-2] == 3 * 5 * 5 + 3 * 4 * 4  # [groups, in, out]
    assert td["agents", "state_value"].shape == (3, 2, 1)
    # the concatenation is no key of its own, which the collector would store every frame
    assert set(td.keys(True, True)) == keys | {("agents", "state_value")}


def test_an_input_the_env_does_not_output_is_refused(cfg_of):
    model = cfg_of("recipe=shield_shared_v1", *VIEW_INPUTS).model
    with pytest.raises(ValueError, match="model.inputs"):
        make_actor(CoverageEnv(n_agents=2), model, "cpu")


def test_the_shared_view_actor_has_the_same_weights_for_any_n(cfg_of):
    """Trained on N, run on M: a shared actor is one network over N-free inputs."""
    model = cfg_of("recipe=shield_shared_v1", *VIEW_INPUTS).model
    small = make_actor(CoverageEnv(n_agents=2, shield=True, **VIEWS), model, "cpu")
    large = make_actor(CoverageEnv(n_agents=5, shield=True, **VIEWS), model, "cpu")
    shapes = {k: v.shape for k, v in small.state_dict().items()}
    assert shapes == {k: v.shape for k, v in large.state_dict().items()}
    large.load_state_dict(small.state_dict())
    env = CoverageEnv(num_envs=2, n_agents=5, shield=True, seed=0, **VIEWS)
    with torch.no_grad():
        assert large(env.reset())["agents", "action"].shape == (2, 5)


def test_the_state_critic_reads_the_global_state_with_one_value_per_agent(cfg_of):
    """``model.critic_state`` with MAPPO: one network on ``state``, its first layer as wide
    as the state (one map, not N observations), one output per agent, each agent's value its
    own output; IPPO's critic keeps the own observation; without the key, a clear error."""
    n = 3
    env = CoverageEnv(num_envs=4, n_agents=n, grid_size=(6, 5), sensing_radius=1.5,
                      comm_range=2.0, global_state=True, seed=0, compile=False)
    torch.manual_seed(0)
    cfg = cfg_of("recipe=tree_residual_mappo_v1")
    critic = make_critic(env, cfg.model, cfg.algo, "cpu")
    assert critic.in_keys == ["state"]
    mlp = next(m for m in critic.modules() if isinstance(m, AgentMLP))
    assert mlp.weights[0].shape == (1, 2 * n + 30, 64) and mlp.weights[-1].shape == (1, 64, n)
    td = env.reset()
    value = critic(td)["agents", "state_value"]
    assert value.shape == (4, n, 1)
    for i in range(n):
        torch.testing.assert_close(value[:, i, 0], reference_mlp(mlp, 0, td["state"])[:, i])
    ippo = cfg_of("recipe=tree_residual_ippo_v1", "model.critic_state=true")
    assert make_critic(env, ippo.model, ippo.algo, "cpu").in_keys == [("agents", "observation")]
    with pytest.raises(ValueError, match="model.critic_state"):
        make_critic(CoverageEnv(n_agents=n), cfg.model, cfg.algo, "cpu")


def reference_mlp(mlp: AgentMLP, group: int, x: torch.Tensor) -> torch.Tensor:
    """Network ``group`` of ``mlp`` applied to one input vector ``x``, written out."""
    for k, (w, b) in enumerate(zip(mlp.weights, mlp.biases, strict=True)):
        x = x @ w[group] + b[group, 0]
        x = torch.relu(x) if k < len(mlp.weights) - 1 else x
    return x


@pytest.mark.parametrize("share", [False, True])
@pytest.mark.parametrize("centralized", [False, True])
def test_agent_mlp_is_one_network_per_agent_or_one_for_all(share, centralized):
    torch.manual_seed(0)
    n, f = 3, 5
    mlp = AgentMLP(f, 2, n, centralized, share, [7, 6], torch.nn.ReLU)
    assert mlp.weights[0].shape == (1 if share else n, n * f if centralized else f, 7)
    x = torch.randn(4, 2, n, f)  # two leading batch dims
    out = mlp(x)
    assert out.shape == (4, 2, n, 2)
    for i in range(n):
        seen = x.flatten(-2) if centralized else x[..., i, :]
        expected = reference_mlp(mlp, 0 if share else i, seen)
        torch.testing.assert_close(out[..., i, :], expected, rtol=1e-5, atol=1e-6)


def test_agent_mlp_initialises_like_nn_linear():
    torch.manual_seed(0)
    mlp = AgentMLP(400, 5, 4, False, False, [256], torch.nn.ReLU)
    for w, b, fan_in in zip(mlp.weights, mlp.biases, (400, 256), strict=True):
        bound = fan_in ** -0.5
        assert w.abs().max() <= bound and b.abs().max() <= bound
        assert w.std().item() == pytest.approx(bound / 3 ** 0.5, rel=0.05)  # uniform's std
    assert not torch.equal(mlp.weights[0][0], mlp.weights[0][1])  # each agent its own draw


def test_a_residual_actor_adds_the_bonus_on_its_priors_move(cfg_of):
    """model.prior: logits = the network's + prior_logit on the baseline's move; argmax with a
    large bonus is the baseline, move for move, along a rollout."""
    from covrl.baselines.formation import FormationBaseline

    env = CoverageEnv(num_envs=4, n_agents=3, grid_size=(12, 12), sensing_radius=2.0,
                      comm_range=4.0, shield=True, collision_resolution=False, seed=0,
                      compile=False)
    residual = make_actor(env, cfg_of("recipe=shield_shared_v1", "model.prior=formation",
                                      "model.prior_logit=100").model, "cpu")
    network = next(m for m in residual.modules() if isinstance(m, ResidualLogits)).logits
    formation = FormationBaseline(env)
    td = env.reset()
    for _ in range(20):
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            net = network(td.clone())["agents", "logits"]
            out = residual(td.clone())
        move = formation(td.clone())["agents", "action"]
        bonus = 100 * torch.nn.functional.one_hot(move, 5)
        torch.testing.assert_close(out["agents", "logits"], net + bonus)
        assert torch.equal(out["agents", "action"], move)
        td = env.step(td.set(("agents", "action"), move))["next"]
    td["agents", "alive"][:, 0] = False  # the prior sees who has failed: agent 1 leads
    with torch.no_grad():
        bonus = residual(td.clone())["agents", "logits"] - network(td.clone())["agents", "logits"]
    move = formation(td.clone())["agents", "action"]
    assert torch.equal(bonus.argmax(-1), move) and (move != formation(td.exclude(
        ("agents", "alive")))["agents", "action"]).any()


def test_a_residual_actor_reads_the_prior_move_the_rollout_policy_kept(cfg_of):
    """On the rollout policy's frames (the loss's minibatches) the residual reads the prior's
    move kept there instead of running its prior again: the same logits; another kept move
    takes the bonus with it. The actor's own rollouts, which carry its outputs into the next
    step's input, never give it a stale move."""
    env = CoverageEnv(num_envs=4, n_agents=3, grid_size=(12, 12), sensing_radius=2.0,
                      comm_range=4.0, shield=True, seed=0, compile=False)
    model = cfg_of("recipe=formation_residual_v1", "model.prior=formation_local").model
    actor = make_actor(env, model, "cpu")
    residual = next(m for m in actor.modules() if isinstance(m, ResidualLogits))
    with torch.no_grad():
        batch = env.rollout(8, RolloutPolicy(actor)).reshape(-1)
        fresh = residual(batch.exclude(ROLLOUT_PRIOR, PRIOR_ACTION))
        kept = residual(batch.clone())
        other = (batch[ROLLOUT_PRIOR] + 1) % 5
        planted = residual(batch.clone().set(ROLLOUT_PRIOR, other))
        own = env.rollout(8, actor)
        again = torch.stack([residual(own[:, t].exclude(PRIOR_ACTION))[PRIOR_ACTION]
                             for t in range(8)], 1)
    assert torch.equal(fresh[PRIOR_ACTION], batch[ROLLOUT_PRIOR])
    assert (batch[ROLLOUT_PRIOR] != batch[ROLLOUT_PRIOR][0]).any()  # the moves vary
    torch.testing.assert_close(kept["agents", "logits"], fresh["agents", "logits"])
    shift = residual.bonus * (torch.nn.functional.one_hot(other, 5) -
                              torch.nn.functional.one_hot(batch[ROLLOUT_PRIOR], 5))
    torch.testing.assert_close(planted["agents", "logits"], fresh["agents", "logits"] + shift)
    assert torch.equal(again, own[PRIOR_ACTION])


@pytest.mark.parametrize(("override", "match"), [("model.prior=nobody", "model.prior"),
                                                 ("model.prior_logit=0", "model.prior_logit")])
def test_a_bad_prior_is_refused(cfg_of, override, match):
    model = cfg_of("recipe=shield_shared_v1", "model.prior=formation", override).model
    with pytest.raises(ValueError, match=match):
        make_actor(CoverageEnv(n_agents=2, shield=True), model, "cpu")


@pytest.mark.parametrize("prior", [None, "formation_local"])
def test_no_reversal_bars_undoing_the_own_last_move_unless_the_prior_undoes_it(prior, cfg_of):
    """model.no_reversal: the move that undoes an agent's last move (north <-> south,
    east <-> west) loses BAR from its logit, except where the last move was hold or a prior
    takes that move; every other logit is the network's (or the residual's). Refused without
    env.last_move."""
    overrides = ("recipe=formation_residual_v1", f"model.prior={prior or 'null'}",
                 "model.no_reversal=true")
    kwargs = dict(num_envs=64, n_agents=3, grid_size=(12, 12), sensing_radius=2.0,
                  comm_range=4.0, shield=True, seed=0, compile=False)
    env = CoverageEnv(**kwargs, last_move=True)
    actor = make_actor(env, cfg_of(*overrides).model, "cpu")
    rule = next(m for m in actor.modules() if isinstance(m, ResidualLogits | NoReversal))
    td = env.reset()
    last = torch.randint(0, 5, td[LAST_MOVE].shape, generator=torch.Generator().manual_seed(0))
    td.set(LAST_MOVE, last)
    with torch.no_grad():
        barred_logits = rule(td.clone())["agents", "logits"]
        if prior:
            rule.no_reversal = False
            free = rule(td.clone())
        else:
            free = rule.logits(td.clone())
    back = torch.tensor([1, 0, 3, 2, 4])[last]
    barred = (back != free[PRIOR_ACTION]) & (last != 4) if prior else last != 4
    assert barred.any() and (~barred).any()
    expected = free["agents", "logits"] - BAR * torch.nn.functional.one_hot(back, 5) * \
        barred.unsqueeze(-1)
    torch.testing.assert_close(barred_logits, expected)
    with pytest.raises(ValueError, match="env.last_move"):
        make_actor(CoverageEnv(**kwargs), cfg_of(*overrides).model, "cpu")


@pytest.mark.parametrize("recipe", ["tree_residual_mappo_v1", "paper"])
def test_the_rollout_policy_draws_the_actors_moves(recipe, cfg_of):
    """RolloutPolicy, as training collects with it: eager, it writes the actor's logits, prior
    moves (a second time under ROLLOUT_PRIOR) and, from the same generator state, the very
    moves the actor's distribution draws, with their log-probabilities; compiled, the same to
    float32 tolerance and the same moves (drawn and most likely), step after step, with the
    actor's parameters."""
    cfg = cfg_of(f"recipe={recipe}")
    masked = recipe != "paper"
    env = CoverageEnv(num_envs=3, n_agents=3, grid_size=(10, 10), sensing_radius=2.0,
                      comm_range=4.0, shield=masked, last_move=masked, seed=0, compile=False)
    torch.manual_seed(0)
    actor = make_actor(env, cfg.model, "cpu")
    eager, compiled = RolloutPolicy(actor), RolloutPolicy(actor, compile=True)
    assert {p.data_ptr() for p in compiled.parameters()} == {p.data_ptr()
                                                              for p in actor.parameters()}
    keys = list(actor.out_keys)
    assert sorted(eager.out_keys) == sorted(keys + ([ROLLOUT_PRIOR] if masked else []))
    td = env.reset()
    for mode in (ExplorationType.RANDOM, ExplorationType.DETERMINISTIC):
        with set_exploration_type(mode):
            for t in range(30):
                outs = []
                for policy in (actor, eager, compiled):
                    torch.manual_seed(t)
                    with torch.no_grad():
                        outs.append(policy(td.clone()))
                expected = outs[0]
                for out in outs[1:]:
                    for key in keys:
                        if out[key].is_floating_point():
                            torch.testing.assert_close(out[key], expected[key])
                        else:
                            assert torch.equal(out[key], expected[key]), (mode, t, key)
                if masked:  # only allowed moves; the prior's move kept for the loss
                    assert torch.equal(outs[1][ROLLOUT_PRIOR], expected[PRIOR_ACTION])
                    assert expected["agents", "action_mask"].gather(
                        -1, expected["agents", "action"].unsqueeze(-1)).all()
                td = env.step(outs[2])["next"]
    assert compiled.scores.fn is compiled.scores.compiled  # it compiled, no fallback


def test_the_fused_optimizer_takes_adams_steps():
    """make_optimizer's fused Adam: the parameters of 50 steps on the same gradients as
    ``torch.optim.Adam``'s, to float32 rounding, and they moved."""
    torch.manual_seed(0)
    shapes = [(4, 30, 16), (4, 1, 16), (16, 5), (5,)]
    start = [torch.randn(s) for s in shapes]
    fused, plain = ([torch.nn.Parameter(p.clone()) for p in start] for _ in range(2))
    optims = make_optimizer(fused, 1e-2), torch.optim.Adam(plain, lr=1e-2)
    for _ in range(50):
        grads = [torch.randn(s) for s in shapes]
        for params, optim in zip((fused, plain), optims, strict=True):
            for p, g in zip(params, grads, strict=True):
                p.grad = g.clone()
            optim.step()
    for f, p, s in zip(fused, plain, start, strict=True):
        torch.testing.assert_close(f, p)
        assert (f - s).abs().max() > 0.1


