"""Actors and critics: the inputs they read, the shield's mask, independence of N."""

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from covrl.envs import CoverageEnv
from covrl.models import (
    BAR,
    EXPLORER,
    LAST_MOVE,
    LEARNING_REWARD,
    PRIOR_ACTION,
    ROLLOUT_PRIOR,
    AgentMLP,
    InputNorm,
    OnInputs,
    ResidualLogits,
    RolloutPolicy,
    make_actor,
    make_critic,
    make_loss,
    make_optimizer,
    prior_cross_entropy,
    update_input_norms,
)

VIEWS = dict(grid_size=(8, 8), sensing_radius=1.5, comm_range=2.0, view_radius=2,
             coarse_size=4)
VIEW_INPUTS = ("model.inputs=[local_view,coarse_view]",)


def test_the_shielded_actor_samples_only_allowed_moves(cfg_of):
    model = cfg_of("recipe=shared", *VIEW_INPUTS).model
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
    model = cfg_of("recipe=shared", *VIEW_INPUTS).model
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
    model = cfg_of("recipe=shared", *VIEW_INPUTS).model
    with pytest.raises(ValueError, match="model.inputs"):
        make_actor(CoverageEnv(n_agents=2), model, "cpu")


def test_the_shared_view_actor_has_the_same_weights_for_any_n(cfg_of):
    """Trained on N, run on M: a shared actor is one network over N-free inputs."""
    model = cfg_of("recipe=shared", *VIEW_INPUTS).model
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
    cfg = cfg_of("recipe=covrl", "algo=mappo", "model.critic_state=true")
    critic = make_critic(env, cfg.model, cfg.algo, "cpu")
    assert critic.in_keys == ["state"]
    mlp = next(m for m in critic.modules() if isinstance(m, AgentMLP))
    assert mlp.weights[0].shape == (1, 2 * n + 30, 64) and mlp.weights[-1].shape == (1, 64, n)
    td = env.reset()
    value = critic(td)["agents", "state_value"]
    assert value.shape == (4, n, 1)
    for i in range(n):
        torch.testing.assert_close(value[:, i, 0], reference_mlp(mlp, 0, td["state"])[:, i])
    ippo = cfg_of("recipe=covrl", "algo=ippo", "model.critic_state=true")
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


def test_the_cnn_model_encodes_each_map_and_its_shared_weights_do_not_depend_on_n(cfg_of):
    model = cfg_of("recipe=shared", "model=cnn").model
    shapes = []
    for n in (2, 5):
        env = CoverageEnv(num_envs=3, n_agents=n, compile=False, **VIEWS)
        actor = make_actor(env, model, "cpu")
        td = actor(env.reset())
        assert td["agents", "logits"].shape == (3, n, 5)
        shapes.append({k: v.shape for k, v in actor.state_dict().items()})
        convs = [m for m in actor.modules() if isinstance(m, torch.nn.Conv2d)]
        assert len(convs) == 2 * len(model.conv)  # one encoder per map input
    assert shapes[0] == shapes[1]
    # 5 x 5 local view: 16 x 5 x 5 -> 32 x 3 x 3 -> 32 x 2 x 2; 4 x 4 coarse view:
    # 16 x 4 x 4 -> 32 x 2 x 2 -> 32 x 1 x 1
    first = next(m for m in actor.modules() if isinstance(m, AgentMLP)).weights[0]
    assert first.shape[-2] == 32 * 2 * 2 + 32 * 1 * 1


def test_per_agent_cnn_encoders_keep_each_agents_input_apart(cfg_of):
    from covrl.models import ConvEncoder

    torch.manual_seed(0)
    encoder = ConvEncoder(3, [4, 8], n_agents=3, share_params=False)
    x = torch.randn(2, 3, 3, 5, 5)
    out = encoder(x)
    changed = x.clone()
    changed[:, 1] += 1.0  # agent 1's input only
    moved = (encoder(changed) - out).abs().amax((0, 2))
    assert moved[1] > 0 and moved[0] == 0 and moved[2] == 0
    with pytest.raises(ValueError, match="model.conv"):
        make_actor(CoverageEnv(n_agents=2, compile=False), cfg_of("model.conv=[8]").model, "cpu")


def test_the_agent_index_lets_a_shared_actor_tell_agents_apart(cfg_of):
    model = cfg_of("recipe=shared", "model.agent_index=3").model
    env = CoverageEnv(num_envs=2, n_agents=3, compile=False, **VIEWS)
    actor = make_actor(env, model, "cpu")
    td = env.reset()
    td.set(("agents", "observation"), td["agents", "observation"][:, :1].expand(2, 3, -1))
    logits = actor(td)["agents", "logits"]  # the same observation for all three agents
    assert not torch.allclose(logits[:, 0], logits[:, 1])
    first = next(m for m in actor.modules() if isinstance(m, AgentMLP)).weights[0]
    assert first.shape == (1, 2 + 8 * 8 + 3, 256)  # one network, index appended
    wide = make_actor(env, cfg_of("recipe=shared", "model.agent_index=8").model, "cpu")
    assert next(m for m in wide.modules() if isinstance(m, AgentMLP)).weights[0].shape[1] == \
        2 + 8 * 8 + 8  # one-hot over 8, whatever N (<= 8) is
    with pytest.raises(ValueError, match="model.agent_index"):
        make_actor(env, cfg_of("model.agent_index=2").model, "cpu")


def test_a_residual_actor_adds_the_bonus_on_its_priors_move(cfg_of):
    """model.prior: logits = the network's + prior_logit on the baseline's move; argmax with a
    large bonus is the baseline, move for move, along a rollout."""
    from covrl.baselines import FormationBaseline

    env = CoverageEnv(num_envs=4, n_agents=3, grid_size=(12, 12), sensing_radius=2.0,
                      comm_range=4.0, shield=True, collision_resolution=False, seed=0,
                      compile=False)
    residual = make_actor(env, cfg_of("recipe=shared", "model.prior=formation",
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
    actor = make_actor(env, cfg_of("recipe=residual", "model.prior=formation_local").model,
                       "cpu")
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
    model = cfg_of("recipe=shared", "model.prior=formation", override).model
    with pytest.raises(ValueError, match=match):
        make_actor(CoverageEnv(n_agents=2, shield=True), model, "cpu")


def test_the_pull_toward_the_prior_is_its_moves_cross_entropy_and_raises_its_probability(
        cfg_of):
    """train.prior_coef's term: -log pi(prior's move) by hand (a softmax over the allowed
    moves), averaged over the agent-steps where the shield allows that move; descending it
    alone makes the prior's move more likely."""
    cfg = cfg_of("recipe=residual", "model.prior=formation_local", "algo=mappo")
    env = CoverageEnv(num_envs=4, n_agents=3, grid_size=(12, 12), sensing_radius=2.0,
                      comm_range=4.0, shield=True, seed=0, compile=False)
    torch.manual_seed(0)
    actor = make_actor(env, cfg.model, "cpu")
    loss = make_loss(actor, make_critic(env, cfg.model, cfg.algo, "cpu"), env, cfg.algo,
                     cfg.train, "cpu")
    with torch.no_grad():
        batch = env.rollout(6, actor).reshape(-1)
    mask, move = batch["agents", "action_mask"], batch[PRIOR_ACTION]
    allowed = mask.gather(-1, move.unsqueeze(-1)).squeeze(-1)
    assert allowed.any() and move.shape == batch["agents", "action"].shape
    residual = next(m for m in actor.modules() if isinstance(m, ResidualLogits))

    def by_hand():
        with torch.no_grad():
            logits = residual(batch.clone())["agents", "logits"]
        log_p = logits.masked_fill(~mask, float("-inf")).log_softmax(-1)
        return -log_p.gather(-1, move.unsqueeze(-1)).squeeze(-1)[allowed].mean()

    before = by_hand()
    torch.testing.assert_close(prior_cross_entropy(loss, batch).detach(), before)
    optim = torch.optim.SGD(loss.actor_network_params.values(True, True), lr=0.1)
    for _ in range(5):
        prior_cross_entropy(loss, batch).backward()
        optim.step()
        optim.zero_grad()
    assert by_hand() < before


def test_no_reversal_bars_undoing_the_own_last_move_unless_the_prior_undoes_it(cfg_of):
    """model.no_reversal: the move that undoes an agent's last move (north <-> south,
    east <-> west) loses BAR from its logit, except where the prior takes that move or the
    last move was hold; every other logit is the residual's. Refused without env.last_move."""
    overrides = ("recipe=residual", "model.prior=formation_local", "model.no_reversal=true")
    kwargs = dict(num_envs=64, n_agents=3, grid_size=(12, 12), sensing_radius=2.0,
                  comm_range=4.0, shield=True, seed=0, compile=False)
    env = CoverageEnv(**kwargs, last_move=True)
    actor = make_actor(env, cfg_of(*overrides).model, "cpu")
    residual = next(m for m in actor.modules() if isinstance(m, ResidualLogits))
    td = env.reset()
    last = torch.randint(0, 5, td[LAST_MOVE].shape, generator=torch.Generator().manual_seed(0))
    td.set(LAST_MOVE, last)
    with torch.no_grad():
        barred_logits = residual(td.clone())["agents", "logits"]
        residual.no_reversal = False
        free = residual(td.clone())
    move = free[PRIOR_ACTION]
    back = torch.tensor([1, 0, 3, 2, 4])[last]
    barred = (back != move) & (last != 4)
    assert barred.any() and (~barred).any()
    expected = free["agents", "logits"] - BAR * torch.nn.functional.one_hot(back, 5) * \
        barred.unsqueeze(-1)
    torch.testing.assert_close(barred_logits, expected)
    with pytest.raises(ValueError, match="env.last_move"):
        make_actor(CoverageEnv(**kwargs), cfg_of(*overrides).model, "cpu")


@pytest.mark.parametrize("recipe", ["covrl", "paper"])
def test_the_rollout_policy_draws_the_actors_moves(recipe, cfg_of):
    """RolloutPolicy, as training collects with it: eager, it writes the actor's logits, prior
    moves (a second time under ROLLOUT_PRIOR) and, from the same generator state, the very
    moves the actor's distribution draws, with their log-probabilities; compiled, the same to
    float32 tolerance and the same moves (drawn and most likely), step after step, with the
    actor's parameters."""
    cfg = cfg_of(f"recipe={recipe}")
    masked = recipe == "covrl"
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


def test_with_one_explorer_one_agent_per_env_samples_and_the_others_take_the_mode(cfg_of):
    """train.explorers=one: under RANDOM exploration exactly one agent of each env, drawn
    anew each step (every agent in turn over many steps), may leave its most likely move;
    the others take it; DETERMINISTIC marks no explorer."""
    cfg = cfg_of("recipe=covrl")
    env = CoverageEnv(num_envs=4, n_agents=3, grid_size=(10, 10), sensing_radius=2.0,
                      comm_range=4.0, shield=True, last_move=True, seed=0, compile=False)
    torch.manual_seed(0)
    actor = make_actor(env, cfg.model, "cpu")
    policy = RolloutPolicy(actor, one_explorer=True)
    td, chosen, left_mode = env.reset(), torch.zeros(3), 0
    with set_exploration_type(ExplorationType.RANDOM):
        for _ in range(200):
            out = policy(td.clone())
            explorer = out[EXPLORER]
            assert explorer.shape == (4, 3) and (explorer.sum(-1) == 1).all()
            mode = out["agents", "logits"].masked_fill(~out["agents", "action_mask"],
                                                       float("-inf")).argmax(-1)
            assert torch.equal(out["agents", "action"][~explorer], mode[~explorer])
            left_mode += int((out["agents", "action"] != mode)[explorer].sum())
            chosen += explorer.sum(0)
            td = env.step(out)["next"]
    assert left_mode > 0 and (chosen > 200 * 4 / 3 * 0.8).all()
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        assert not policy(td.clone())[EXPLORER].any()


def test_with_one_explorer_the_loss_learns_from_the_explorers_frames_only(tiny_cfg):
    """The loss reads EXPLORER as its mask: what the other agents' frames hold changes none
    of its terms; what the explorers' hold does. (Without PopArt, whose statistics of the
    value targets count every agent's.)"""
    from covrl.train import make_collector, make_train_env, values_of_states

    cfg = tiny_cfg("recipe=covrl", "train.explorers=one", "train.value_norm=false")
    env = make_train_env(cfg)
    actor, critic = make_actor(env, cfg.model, "cpu"), make_critic(env, cfg.model, cfg.algo,
                                                                    "cpu")
    loss = make_loss(actor, critic, env, cfg.algo, cfg.train, "cpu")
    frames = cfg.train.num_envs * cfg.env.max_steps
    collector = make_collector(env, RolloutPolicy(actor, one_explorer=True), frames, frames,
                               "cpu")
    data = next(iter(collector))
    collector.shutdown()
    data.set(("next", *LEARNING_REWARD), data["next", "agents", "reward"])
    with torch.no_grad():
        values_of_states(critic, data)
        loss.value_estimator(data)
    batch = data.exclude("next").reshape(-1)
    explorer = batch[EXPLORER]
    assert explorer.any() and not explorer.all()
    terms = ("loss_objective", "loss_critic", "loss_entropy")

    def losses(td):
        out = loss(td)
        return torch.stack([out[k] for k in terms])

    noise = torch.randn(batch["agents", "action_log_prob"].shape)
    others = batch.clone()
    others["agents", "action_log_prob"] += noise * ~explorer  # the old log-probs
    others["value_target"] += noise.unsqueeze(-1) * ~explorer.unsqueeze(-1)
    torch.testing.assert_close(losses(others), losses(batch))
    explorers = batch.clone()
    explorers["agents", "action_log_prob"] += noise * explorer
    assert not torch.allclose(losses(explorers)[0], losses(batch)[0])


def test_input_norm_keeps_the_mean_and_variance_of_every_frame_it_was_given():
    """Two updates give the statistics of both batches at once (Chan et al.'s update); the
    output is (x - mean) / sqrt(var + eps), clipped; before any update, the identity."""
    torch.manual_seed(0)
    norm = InputNorm(3)
    x = torch.randn(5, 3)
    torch.testing.assert_close(norm(x), x)
    a, b = torch.randn(7, 2, 3) * 4 + 1, torch.randn(11, 3) - 2
    norm.update(a)
    norm.update(b)
    frames = torch.cat([a.reshape(-1, 3), b])
    var, mean = torch.var_mean(frames, 0, correction=0)
    torch.testing.assert_close(norm.mean, mean)
    torch.testing.assert_close(norm.var, var)
    assert norm.count == 25
    far = torch.tensor([[1e6, 0.0, -1e6]])
    expected = ((far - mean) / (var + InputNorm.EPS).sqrt()).clamp(-10, 10)
    torch.testing.assert_close(norm(far), expected)
    assert norm(far)[0, 0] == 10 and norm(far)[0, 2] == -10


def test_with_input_norm_the_actor_and_critic_learn_on_the_batches_statistics(cfg_of):
    """update_input_norms gives the actor's and the critic's norm the statistics of the
    features each reads from the batch; the loss and a policy compiled before the update use
    them; the checkpointed state holds them; a convolutional model refuses the option."""
    cfg = cfg_of("recipe=covrl", "algo=mappo", "model.critic_state=false", "model.input_norm=true")
    env = CoverageEnv(num_envs=3, n_agents=3, grid_size=(10, 10), sensing_radius=2.0,
                      comm_range=4.0, shield=True, last_move=True, seed=0, compile=False)
    torch.manual_seed(0)
    actor = make_actor(env, cfg.model, "cpu")
    critic = make_critic(env, cfg.model, cfg.algo, "cpu")
    loss = make_loss(actor, critic, env, cfg.algo, cfg.train, "cpu")
    compiled = RolloutPolicy(actor, compile=True)
    td = env.reset()
    with torch.no_grad():
        compiled(td.clone())  # compiled with the identity statistics
    batch = env.rollout(6, RolloutPolicy(actor))
    update_input_norms(batch, actor, critic)
    nets = [m for module in (actor, critic) for m in module.modules() if isinstance(m, OnInputs)]
    assert len(nets) == 2  # the actor's network and the critic's
    features = batch["agents", "observation"].flatten(-1)  # what both read, [6, 3, 3, 102]
    var, mean = torch.var_mean(features.reshape(-1, features.shape[-1]), 0, correction=0)
    for net in nets:
        torch.testing.assert_close(net.norm.mean, mean)
        torch.testing.assert_close(net.norm.var, var)
    params = loss.actor_network_params.flatten_keys(".")
    [key] = [k for k in params.keys() if k.endswith("norm.mean")]
    torch.testing.assert_close(params[key], mean)  # what the loss runs the actor with
    assert any(k.endswith("norm.mean") for k in actor.state_dict())
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        expected = actor(td.clone())["agents", "logits"]
        torch.testing.assert_close(compiled(td.clone())["agents", "logits"], expected)
    assert compiled.scores.fn is compiled.scores.compiled
    views = CoverageEnv(num_envs=2, n_agents=2, **VIEWS)
    with pytest.raises(ValueError, match="model.input_norm"):
        make_actor(views, cfg_of("model=cnn", "model.input_norm=true").model, "cpu")
