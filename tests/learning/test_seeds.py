"""Seeds side by side in one process (``train.seeds``): each seed's networks, update and run
are those of its single-seed run, and no seed's data reaches another seed's weights."""

import json

import pytest
import torch
from tensordict import TensorDict

from covrl.config import validate
from covrl.learning.algorithms import make_loss, make_optimizer
from covrl.learning.checkpoint import load_checkpoint, policy_from_checkpoint
from covrl.learning.collectors import make_collector, make_train_env
from covrl.learning.loop import networks, ppo_update, seed_config, seed_part, train
from covrl.learning.policy import RolloutPolicy
from covrl.learning.seeds import Seeds, clip_grad_norm, stack, unstack

SEEDS = [0, 1, 2]
# one per kind of network: per-agent MLPs (the paper's), a shared MLP with a residual prior,
# MAPPO's critic on every agent's inputs and on the global state, the message-passing student
KINDS = {
    "paper": ("recipe=paper",),
    "shared residual": ("recipe=tree_residual_ippo_v1",),
    "mappo": ("recipe=paper", "algo=mappo"),
    "mappo state": ("recipe=tree_residual_mappo_v1",),
    "gnn": ("recipe=student_soft_v1", "train.dagger_iterations=0", "train.episodes=8",
            "env.coarse_size=3", "env.view_radius=2"),
}


def stacked_run(tiny_cfg, *overrides):
    """The modules a ``train.seeds=SEEDS`` run trains, and one batch collected with them."""
    cfg = tiny_cfg(*overrides, f"train.seeds={SEEDS}", "train.value_norm=true")
    env = make_train_env(cfg)
    actors, critics = networks(cfg, env, "cpu")
    actor, critic = stack(actors), stack(critics)
    frames = cfg.train.num_envs * cfg.env.max_steps
    collector = make_collector(env, RolloutPolicy(actor), frames * len(SEEDS),
                               frames * len(SEEDS), "cpu")
    data = next(iter(collector)).clone()
    collector.shutdown()
    return cfg, env, actors, critics, actor, critic, data


def generators():
    return [torch.Generator().manual_seed(seed + 100) for seed in SEEDS]


def weights(module) -> TensorDict:
    return TensorDict.from_module(module).data.clone()


@pytest.mark.parametrize("kind", KINDS)
def test_each_seeds_networks_and_first_update_are_its_single_seed_runs(tiny_cfg, kind):
    cfg, env, actors, critics, actor, critic, data = stacked_run(tiny_cfg, *KINDS[kind])
    for seed, own_actor, own_critic in zip(SEEDS, actors, critics, strict=True):
        single = seed_config(cfg, seed)
        (single_actor,), (single_critic,) = networks(single, make_train_env(single), "cpu")
        for built, alone in ((own_actor, single_actor), (own_critic, single_critic)):
            assert (weights(built) == weights(alone)).all()  # the same initial weights
    # the stacked networks run each seed's own on its envs
    td = data[:, 0].exclude("next")
    logits = actor(td.clone()).get(("agents", "logits"))
    for k, own_actor in enumerate(actors):
        part = td[k * cfg.train.num_envs:(k + 1) * cfg.train.num_envs].clone()
        torch.testing.assert_close(logits.unflatten(0, (3, -1))[k],
                                   own_actor(part).get(("agents", "logits")))

    loss = make_loss(actor, critic, env, cfg.algo, cfg.train, "cpu")
    optim = make_optimizer(loss.parameters(), cfg.train.lr)
    losses = ppo_update(loss, optim, data.clone(), cfg.train, generators=generators())
    unstack(actor, actors)
    unstack(critic, critics)
    for k, seed in enumerate(SEEDS):
        single = seed_config(cfg, seed)
        (a,), (c,) = networks(single, env, "cpu")
        single_loss = make_loss(a, c, env, single.algo, single.train, "cpu")
        single_optim = make_optimizer(single_loss.parameters(), single.train.lr)
        part = seed_part(data, k, len(SEEDS)).clone()
        own = ppo_update(single_loss, single_optim, part, single.train,
                         generators=[generators()[k]])
        for trained, alone in ((actors[k], a), (critics[k], c)):
            torch.testing.assert_close(weights(trained), weights(alone), rtol=1e-4,
                                       atol=1e-5)
        assert not (weights(a) == weights(networks(single, env, "cpu")[0][0])).all()
        for key in ("loss_objective", "loss_critic", "grad_norm"):
            torch.testing.assert_close(losses[key][k], own[key], rtol=1e-4, atol=1e-6)


def test_a_seeds_data_does_not_reach_the_other_seeds_weights(tiny_cfg):
    cfg, env, _, _, _, _, data = stacked_run(tiny_cfg, "recipe=paper")
    after = []
    for perturbed in (False, True):
        actor, critic = (stack(modules) for modules in networks(cfg, env, "cpu"))
        batch = data.clone()
        if perturbed:  # seed 1's rewards and observations, nothing of seeds 0 and 2
            part = slice(cfg.train.num_envs, 2 * cfg.train.num_envs)
            for key in (("next", "agents", "reward"), ("agents", "observation")):
                value = batch.get(key)
                value[part] = torch.randn_like(value[part]) * 50
        loss = make_loss(actor, critic, env, cfg.algo, cfg.train, "cpu")
        optim = make_optimizer(loss.parameters(), cfg.train.lr)
        ppo_update(loss, optim, batch, cfg.train, generators=generators())
        after.append(weights(loss))
    plain, changed = after
    # each seed's part of every stacked tensor (not PopArt's debiasing count, one for all)
    stacked = [key for key, v in plain.items(True, True) if v.ndim]
    part = lambda td, key, k: td.get(key).unflatten(0, (len(SEEDS), -1))[k]  # noqa: E731
    for key in stacked:
        for k in (0, 2):
            assert torch.equal(part(plain, key, k), part(changed, key, k)), (k, key)
    assert any(not torch.equal(part(plain, key, 1), part(changed, key, 1)) for key in stacked)


def test_seeds_module_runs_copy_s_on_part_s():
    nets = [torch.nn.Linear(3, 2) for _ in range(4)]
    stacked = Seeds(nets)
    x = torch.randn(8, 3)
    expected = torch.cat([net(part) for net, part in zip(nets, x.split(2), strict=True)])
    torch.testing.assert_close(stacked(x), expected)
    torch.testing.assert_close(stacked(x.reshape(4, 2, 3)), expected.reshape(4, 2, 2))
    other = torch.nn.Linear(3, 2)
    stacked.copy_to(2, other)
    assert torch.equal(other.weight, nets[2].weight) and torch.equal(other.bias, nets[2].bias)


def test_each_seeds_gradient_is_clipped_on_its_own():
    nets = [torch.nn.Linear(3, 2) for _ in range(2)]
    stacked = Seeds(nets)
    grads = {"weight": torch.tensor([[[3., 0., 0.], [0., 0., 0.]], [[0.3, 0., 0.], [0., 0., 0.]]]),
             "bias": torch.tensor([[4., 0.], [0.4, 0.]])}
    params = dict(stacked.named_parameters())
    for name, p in params.items():
        p.grad = grads[name.split(".")[-1]].clone()
    norm = clip_grad_norm(list(params.values()), 1.0, seeds=2)
    torch.testing.assert_close(norm, torch.tensor([5.0, 0.5]))  # 3-4-5, hand-computed
    weight = next(p for n, p in params.items() if n.endswith("weight"))
    torch.testing.assert_close(weight.grad[0, 0, 0], torch.tensor(3.0 / (5 + 1e-6)))
    torch.testing.assert_close(weight.grad[1, 0, 0], torch.tensor(0.3))  # under 1: untouched


def test_train_seeds_writes_each_seed_as_its_single_seed_run(tiny_cfg, tmp_path):
    cfg = tiny_cfg("train.seeds=[3,5]", "logger=csv", "train.select_every=1")
    validate(cfg)
    out = train(cfg, tmp_path)
    for seed in (3, 5):
        run = tmp_path / f"seed{seed}"
        result = json.loads((run / "results.json").read_text())
        assert result["config"]["train"]["seed"] == seed
        assert result["config"]["train"]["seeds"] == []
        assert result["seeds_side_by_side"] == [3, 5]
        assert result["frames"] == cfg.train.episodes * cfg.env.max_steps  # its own frames
        assert result["selected_iteration"] >= 1
        assert list((run / "logs").rglob("mean_Z.csv"))
        saved = load_checkpoint(run / "checkpoints" / "last.pt")
        actor, run_cfg = policy_from_checkpoint(saved)
        assert run_cfg.train.seed == seed
        assert saved["stack"] == str(tmp_path / "checkpoints" / "seeds_3_5.pt")
    stack_ckpt = load_checkpoint(tmp_path / "checkpoints" / "seeds_3_5.pt")
    assert len(stack_ckpt["selection"]) == 2 and len(stack_ckpt["generators"]) == 2
    mean = sum(json.loads((tmp_path / f"seed{s}" / "results.json").read_text())
               ["mean_awareness"] for s in (3, 5)) / 2
    assert out["mean_awareness"] == pytest.approx(mean)
    again = train(cfg, tmp_path)  # done: nothing trained again
    assert [r["finished_at"] for r in again["results"]] == \
        [r["finished_at"] for r in out["results"]]


def test_a_stopped_stack_resumes_from_its_checkpoint(tiny_cfg, tmp_path):
    short = tiny_cfg("train.seeds=[0,1]", "logger=csv", "train.episodes=4")
    train(short, tmp_path)  # stands for a stack stopped after 1 of 2 iterations
    for seed in (0, 1):
        (tmp_path / f"seed{seed}" / "results.json").unlink()
    full = tiny_cfg("train.seeds=[0,1]", "logger=csv")
    out = train(full, tmp_path)
    assert [r["iterations"] for r in out["results"]] == [2, 2]  # 1 resumed + 1 more


@pytest.mark.parametrize("overrides, words", [
    (("train.seeds=[0,0]",), "distinct seeds"),
    (("train.seeds=[-1,2]",), "distinct seeds"),
    (("train.seeds=[0,1]", "train.dagger_iterations=1"), "train.dagger_iterations"),
    (("train.seeds=[0,1]", "train.collectors=2"), "train.collectors"),
    (("train.seeds=[0,1]", "model=gnn", "train.configs=[{n_agents: 2}]"), "train.configs"),
])
def test_bad_seeds_are_refused(tiny_cfg, overrides, words):
    with pytest.raises(ValueError, match=r"train\.seeds") as error:
        validate(tiny_cfg(*overrides))
    assert words in str(error.value)
