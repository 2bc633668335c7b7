"""Config composition, tiny IPPO/MAPPO runs, checkpoints, resume and re-evaluation."""

import dataclasses
import gc
import inspect
import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
import torch
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from covrl.config import validate
from covrl.envs import CoverageEnv
from covrl.envs.params import CoverageParams
from covrl.evaluation.rollout import evaluate
from covrl.learning.checkpoint import load_checkpoint, policy_from_checkpoint, save_checkpoint
from covrl.learning.collectors import make_train_env
from covrl.learning.interrupt import StopRequest
from covrl.learning.loop import train
from covrl.learning.policy import make_actor


def test_default_config_is_the_paper_preset(cfg_of):
    cfg = cfg_of()
    assert (cfg.env.n_agents, cfg.env.sensing_radius, cfg.env.comm_range) == (4, 5.0, 15.0)
    assert list(cfg.env.grid_size) == [30, 30] and cfg.env.max_steps == 500
    assert cfg.algo.name == "ippo" and not cfg.algo.centralised_critic
    assert list(cfg.model.num_cells) == [256, 256] and cfg.model.activation == "relu"
    assert cfg.train.episodes == 500 and cfg.train.lr == 0.001
    assert cfg.logger.backend == "tensorboard" and cfg.device == "cpu" and cfg.threads is None
    assert cfg.eval.episodes == 10 and not cfg.eval.collision_resolution


@pytest.mark.parametrize("override, key, value", [
    ("algo=mappo", "algo.centralised_critic", True),
    ("algo=ippo", "algo.centralised_critic", False),
    ("env.n_agents=6", "env.n_agents", 6),
    ("env.sensing_radius=7", "env.sensing_radius", 7.0),
    ("env.comm_range=5", "env.comm_range", 5.0),
    ("env.grid_size=[40,20]", "env.grid_size", [40, 20]),
    ("train.episodes=3", "train.episodes", 3),
    ("train.num_envs=2", "train.num_envs", 2),
    ("train.lr=0.0003", "train.lr", 0.0003),
    ("train.seed=7", "train.seed", 7),
    ("device=cuda", "device", "cuda"),
    ("threads=1", "threads", 1),
    ("logger=csv", "logger.backend", "csv"),
    ("model.share_params=true", "model.share_params", True),
    ("eval.sample=true", "eval.sample", True),
])
def test_override_names(override, key, value, cfg_of):
    got = OmegaConf.select(cfg_of(override), key)
    assert (list(got) if OmegaConf.is_list(got) else got) == value


@pytest.mark.parametrize("override", ["env.sensing_radus=3", "train.lr=fast",
                                      "train.episodes=1.5", "algo=sac", "model.share=true"])
def test_typos_and_wrong_types_fail_at_composition(override, cfg_of):
    with pytest.raises(ConfigCompositionException):
        cfg_of(override)


@pytest.mark.parametrize("override, key", [
    ("train.episodes=0", "train.episodes"), ("train.lr=-1", "train.lr"),
    ("train.gamma=1.5", "train.gamma"), ("model.activation=gelu", "model.activation"),
    ("env.grid_size=[3,3,3]", "env.grid_size"), ("eval.episodes=0", "eval.episodes"),
    ("train.reward_scale=0", "train.reward_scale"),
    ("model.no_reversal=true", "model.no_reversal"),  # a rule that reads no last move
    ("model.inputs=[]", "model.inputs"), ("model.name=cnn", "model.name"),
    ("model.prior=nobody", "model.prior"), ("recipe=tree_residual_mappo_v1 algo=ippo", "algo"),
    ("train.critic_coef=-1", "train.critic_coef"),
    ("train.critic_only_iterations=-1", "train.critic_only_iterations"),
    ("threads=0", "threads"),
])
def test_bad_values_fail_with_the_key_named(override, key, cfg_of):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        validate(cfg_of(*override.split()))


def test_library_defaults_are_the_paper_yaml(cfg_of):
    """One list of env parameters: CoverageParams' defaults (what CoverageEnv() builds) are the
    values of covrl/conf/env/paper.yaml, field for field."""
    env_cfg = cfg_of().env
    library = CoverageEnv().params
    fields = [f.name for f in dataclasses.fields(CoverageParams) if f.init]
    assert sorted(k for k in env_cfg if k != "compile") == sorted(fields)
    for name in fields:
        value = env_cfg[name]
        assert (tuple(value) if name == "grid_size" else value) == getattr(library, name), name
    default = inspect.signature(type(CoverageEnv).__call__).parameters["compile"].default
    assert env_cfg.compile == default == "auto"


def test_episodes_must_be_a_multiple_of_num_envs(tiny_cfg):
    with pytest.raises(ValueError, match=r"train\.episodes=15.*train\.num_envs=10"):
        validate(tiny_cfg("train.episodes=15", "train.num_envs=10"))


@pytest.mark.parametrize("overrides", [["algo=ippo", "algo.centralised_critic=true"],
                                       ["algo=mappo", "algo.centralised_critic=false"]])
def test_an_algo_name_that_contradicts_its_critic_is_refused(overrides, tiny_cfg):
    with pytest.raises(ValueError, match=r"algo\.centralised_critic"):
        validate(tiny_cfg(*overrides))


def test_bad_env_values_fail_before_training(tmp_path, tiny_cfg):
    with pytest.raises(ValueError, match="comm_range"):
        train(tiny_cfg("env.comm_range=-2"), tmp_path)


def test_the_recipes_set_their_pieces_and_overrides_apply_on_top(cfg_of):
    paper = cfg_of()
    shared = cfg_of("recipe=shield_shared_v1", "algo=mappo", "env.view_radius=3")
    assert not paper.env.shield and paper.env.reward == "paper"
    assert list(paper.model.inputs) == ["observation"] and not paper.model.share_params
    assert shared.env.shield and shared.model.share_params and shared.env.reward == "paper"
    assert shared.env.view_radius == 3 and shared.algo.name == "mappo"
    assert list(shared.model.inputs) == ["observation"] and shared.model.prior is None
    local = cfg_of("recipe=local_residual_v1", "model.prior_logit=5")
    assert local.env.shield and local.model.share_params and local.env.reward == "awareness"
    assert local.model.prior == "formation_local" and local.model.prior_logit == 5
    assert local.env.last_move and local.model.no_reversal and local.algo.name == "ippo"
    assert list(local.model.num_cells) == [64, 64] and local.train == paper.train
    tree = cfg_of("recipe=tree_residual_ippo_v1", "model.prior_logit=5")  # tree prior, tuned
    assert tree.model == {**local.model, "prior": "formation_tree"}
    assert tree.train == {**paper.train, "select_every": 5, "lr": 0.0013, "epochs": 12,
                          "minibatch_size": 500, "lmbda": 0.81,
                          "clip_epsilon": 0.235, "value_norm": False}
    assert tree.algo.name == "ippo" and tree.recipe_algo == "ippo"
    mappo = cfg_of("recipe=tree_residual_mappo_v1", "model.prior_logit=5")
    assert mappo.model == {**tree.model, "critic_state": True} and mappo.train == tree.train
    assert mappo.algo.name == "mappo" and mappo.recipe_algo == "mappo"
    assert {k: v for k, v in tree.items() if k not in ("recipe", "model", "train")} == {
        k: v for k, v in local.items() if k not in ("recipe", "model", "train", "recipe_algo")
    } | {"recipe_algo": "ippo"}
    wide = cfg_of("recipe=local_residual_wide_v1", "model.prior_logit=5")  # with 256-256
    assert list(wide.model.num_cells) == [256, 256]
    assert {k: v for k, v in wide.items() if k != "recipe"} == {
        k: (v if k != "model" else {**v, "num_cells": [256, 256]}) for k, v in local.items()
        if k != "recipe"}
    residual = cfg_of("recipe=formation_residual_v1")
    assert residual.env.shield and residual.model.share_params
    assert residual.env.reward == "awareness" and residual.model.prior == "formation"
    assert not residual.model.no_reversal
    assert [c.recipe for c in (paper, shared, local, tree, mappo, wide, residual)] == [
        "paper", "shield_shared_v1", "local_residual_v1", "tree_residual_ippo_v1",
        "tree_residual_mappo_v1", "local_residual_wide_v1", "formation_residual_v1"]


def test_recipe_covrl_is_the_current_best_under_its_frozen_name(cfg_of):
    """The alias resolves to one frozen recipe, and what is recorded is that recipe's name."""
    covrl, frozen = cfg_of("recipe=covrl"), cfg_of("recipe=student_ppo_v1")
    assert covrl == frozen and covrl.recipe == "student_ppo_v1"
    assert covrl.model.name == "gnn" and covrl.model.prior is None  # nothing hand-written


def test_tiny_shared_recipe_run_with_views(tmp_path, tiny_cfg):
    result = train(tiny_cfg("recipe=shield_shared_v1", "env.view_radius=1", "env.coarse_size=3",
                            "model.inputs=[local_view,coarse_view]"), tmp_path)
    assert result["recipe"] == "shield_shared_v1" and result["config"]["env"]["shield"]
    assert result["connectivity_score"] == 100.0  # the shield, collision resolution off


@pytest.mark.parametrize("algo", ["ippo", "mappo"])
def test_tiny_tree_residual_recipe_run(algo, tmp_path, tiny_cfg):
    result = train(tiny_cfg(f"recipe=tree_residual_{algo}_v1"), tmp_path)
    assert result["recipe"] == f"tree_residual_{algo}_v1"
    assert result["config"]["model"]["prior"] == "formation_tree"
    assert result["config"]["model"]["critic_state"] == (algo == "mappo")
    assert "selected_iteration" in result  # checkpoint selection
    assert result["connectivity_score"] == 100.0  # the shield, collision resolution off


def test_rollouts_keep_only_what_the_learner_reads(tiny_cfg):
    """The maps the model does not read and the actor's input concatenation are no keys of the
    collected batch, and the collector hands out one batch, refilled each iteration."""
    from covrl.learning.collectors import make_collector
    from covrl.learning.policy import make_actor

    cfg = tiny_cfg()
    env = make_train_env(cfg)
    actor = make_actor(env, cfg.model, "cpu")
    frames = cfg.train.num_envs * cfg.env.max_steps
    collector = make_collector(env, actor, frames, 2 * frames, "cpu")
    batches, positions = [], []
    for data in collector:
        batches.append(data)
        positions.append(data["agents", "position"].clone())
    collector.shutdown()
    keys = set(batches[0].keys(True, True))
    for key in ("z", "awareness", "features"):
        assert ("agents", key) not in keys and ("next", "agents", key) not in keys
    assert ("agents", "observation") in keys and ("next", "agents", "mean_z") in keys
    assert batches[0] is batches[1] and not torch.equal(positions[0], positions[1])


def test_gae_learns_from_scaled_rewards_and_the_logs_show_them_raw(tiny_cfg):
    """``train.reward_scale`` scales what GAE reads, not the batch's rewards: the logged
    episode reward is each agent's raw eq. (8) summed over its episode, after the update."""
    from covrl.learning.algorithms import make_critic, make_loss, make_optimizer
    from covrl.learning.collectors import make_collector
    from covrl.learning.loop import episode_metrics, ppo_update

    cfg = tiny_cfg("train.reward_scale=0.25")
    env = make_train_env(cfg)
    actor = make_actor(env, cfg.model, "cpu")
    loss = make_loss(actor, make_critic(env, cfg.model, cfg.algo, "cpu"), env, cfg.algo,
                     cfg.train, "cpu")
    frames = cfg.train.num_envs * cfg.env.max_steps
    collector = make_collector(env, actor, frames, frames, "cpu")
    data = next(iter(collector))
    collector.shutdown()
    raw = data["next", "agents", "reward"].clone()
    ppo_update(loss, make_optimizer(loss.parameters(), cfg.train.lr), data, cfg.train)
    assert torch.equal(data["next", "agents", "reward"], raw)
    assert torch.equal(data["next", "agents", "learning_reward"], raw * 0.25)
    per_agent = raw[..., 0].sum(1).mean(0)  # [N]: each env's one episode, then the mean
    metrics = episode_metrics(data)
    for i, value in enumerate(per_agent.tolist()):
        assert metrics[f"episode_reward/agent_{i}"] == pytest.approx(value, rel=1e-6)
    assert abs(metrics["episode_reward/mean"]) > 1  # raw: the paper's terms are tens a step


@pytest.mark.parametrize("overrides", [("algo=ippo",), ("recipe=tree_residual_mappo_v1",),
                                       ("recipe=tree_residual_mappo_v1",
                                        "model.critic_state=false")])
def test_gae_on_the_critics_own_values_is_torchrls_estimator_with_its_critic(overrides,
                                                                             tiny_cfg):
    """``ppo_update`` gives the estimator the values of the states and next states, which it
    then only reads: the same advantages and targets as TorchRL's estimator calling the critic
    itself, as TorchRL's reference script calls it. The batch holds one episode and three
    steps of each env: an episode ends inside it, and its last next states follow no step."""
    from covrl.learning.algorithms import make_critic, make_loss, make_optimizer
    from covrl.learning.collectors import make_collector
    from covrl.learning.loop import ppo_update

    cfg = tiny_cfg(*overrides, "train.epochs=1")
    env = make_train_env(cfg)
    actor, critic = make_actor(env, cfg.model, "cpu"), make_critic(env, cfg.model, cfg.algo,
                                                                    "cpu")
    loss = make_loss(actor, critic, env, cfg.algo, cfg.train, "cpu")
    frames = cfg.train.num_envs * (cfg.env.max_steps + 3)
    collector = make_collector(env, actor, frames, frames, "cpu")
    data = next(iter(collector))
    collector.shutdown()
    assert data["next", "done"][:, cfg.env.max_steps - 1].all()
    assert not data["next", "done"][:, -1].any()
    reference = make_loss(actor, critic, env, cfg.algo, cfg.train, "cpu")
    reference.make_value_estimator(gamma=cfg.train.gamma, lmbda=cfg.train.lmbda)
    expected = data.clone()
    expected.set(("next", "agents", "learning_reward"),
                 expected["next", "agents", "reward"] * cfg.train.reward_scale)
    with torch.no_grad():
        reference.value_estimator(expected, params=reference.critic_network_params,
                                  target_params=reference.target_critic_network_params)
    ppo_update(loss, make_optimizer(loss.parameters(), cfg.train.lr), data, cfg.train)
    assert expected["advantage"].abs().max() > 0
    for key in ("advantage", "value_target", ("agents", "state_value"),
                ("next", "agents", "state_value")):
        torch.testing.assert_close(data[key], expected[key])


def test_minibatches_are_the_replay_buffers_and_each_epoch_covers_every_frame():
    """``covrl.learning.loop.minibatches`` draws what TorchRL's replay buffer with
    ``SamplerWithoutReplacement`` drew from the same generator state, rows of every key,
    nested ones included; each epoch holds every frame once."""
    from tensordict import TensorDict
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
    from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement

    from covrl.learning.loop import minibatches

    frames, size, epochs = 60, 15, 3
    data = TensorDict({"frame": torch.arange(frames),
                       "agents": TensorDict({"obs": torch.rand(frames, 3, 7)},
                                            batch_size=[frames, 3])}, batch_size=[frames])
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(frames),
                                    sampler=SamplerWithoutReplacement(), batch_size=size)
    buffer.extend(data)
    torch.manual_seed(3)
    expected = [buffer.sample() for _ in range(epochs * frames // size)]
    torch.manual_seed(3)
    got = list(minibatches(data, size, epochs))
    assert len(got) == len(expected) == 12
    for mine, theirs in zip(got, expected, strict=True):
        assert mine["agents"].batch_size == (size, 3)
        assert torch.equal(mine["frame"], theirs["frame"])
        assert torch.equal(mine["agents", "obs"], theirs["agents", "obs"])
        assert torch.equal(mine["agents", "obs"], data["agents", "obs"][mine["frame"]])
    for epoch in range(epochs):
        seen = torch.cat([b["frame"] for b in got[epoch * 4:(epoch + 1) * 4]])
        assert torch.equal(seen.sort().values, torch.arange(frames))
    assert [b.numel() for b in minibatches(data, 25, 2)] == [25, 25, 25, 25]  # 10 left out


def test_training_compiles_its_env_under_auto(tiny_cfg):

    assert make_train_env(tiny_cfg("env.compile=auto")).step_compiled
    assert not make_train_env(tiny_cfg("env.compile=false")).step_compiled


@pytest.mark.parametrize("algo", ["ippo", "mappo"])
def test_tiny_training_run(algo, tmp_path, tiny_cfg):
    cfg = tiny_cfg(f"algo={algo}")
    torch.manual_seed(cfg.train.seed)
    frozen = gc.get_freeze_count()
    result = train(cfg, tmp_path)
    assert result["frames"] == 8 * 12 and result["iterations"] == 2
    assert gc.get_freeze_count() == frozen  # the loop froze its objects, then let them go
    saved = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert saved["frames"] == 96 and saved["config"]["algo"]["name"] == algo
    # parameters moved away from their seeded initialisation
    fresh = tiny_cfg(f"algo={algo}", "train.episodes=1")
    torch.manual_seed(fresh.train.seed)
    from covrl.learning.policy import make_actor
    initial = make_actor(make_train_env(fresh), fresh.model, "cpu").state_dict()
    changed = [not torch.equal(initial[k], v) for k, v in saved["actor"].items()]
    assert any(changed)
    critic_inputs = [v.shape[-2] for k, v in saved["loss_module"].items()
                     if "critic_network_params" in k and k.endswith("weights.0")]
    obs = 2 + 6 * 6
    assert critic_inputs and critic_inputs[0] == (3 * obs if algo == "mappo" else obs)
    assert list((tmp_path / "tb").rglob("events.out.tfevents.*"))
    on_disk = json.loads((tmp_path / "results.json").read_text())
    for key in ("min_awareness", "max_awareness", "mean_awareness", "connectivity_score",
                "P(c)", "connected_fraction", "collisions", "config", "git_revision",
                "wall_seconds", "per_episode"):
        assert key in on_disk
    assert 0 <= on_disk["connectivity_score"] <= 100
    assert len(on_disk["per_episode"]["mean_awareness"]) == 2


def test_losses_are_finite_in_the_csv_log(tmp_path, tiny_cfg):
    train(tiny_cfg("logger=csv"), tmp_path)
    scalars = tmp_path / "logs" / "train" / "scalars"
    for name in ("loss_objective", "loss_critic", "loss_entropy", "entropy"):
        rows = (scalars / "loss" / f"{name}.csv").read_text().split()
        assert len(rows) == 2
        assert all(torch.isfinite(torch.tensor(float(r.split(",")[1]))) for r in rows)
    assert (scalars / "episode_reward" / "agent_0.csv").exists()
    assert (scalars / "connectivity" / "xi.csv").exists()


def test_resume_continues_the_frame_count_and_the_wall_time(tmp_path, tiny_cfg):
    first = train(tiny_cfg("train.episodes=4"), tmp_path / "a")
    assert first["frames"] == 48 and "earlier_processes" not in first
    ckpt = tmp_path / "a" / "checkpoints" / "last.pt"
    saved = load_checkpoint(ckpt)
    (own,) = saved["processes"]  # the first run's one process
    assert own["revision"] == first["git_revision"]
    assert 0 < own["seconds"] <= first["wall_seconds"]
    before = {"revision": "earlier", "seconds": 1000.0}  # as if it had run 1000 s
    save_checkpoint(ckpt, **{**saved, "processes": [before]})
    tick = time.perf_counter()
    resumed = train(tiny_cfg("train.episodes=12", f"train.resume={ckpt}"), tmp_path / "b")
    this_process = time.perf_counter() - tick
    assert resumed["frames"] == 144 and resumed["iterations"] == 3
    assert resumed["earlier_processes"] == [before]
    assert before["seconds"] < resumed["wall_seconds"] <= before["seconds"] + this_process
    later = load_checkpoint(tmp_path / "b" / "checkpoints" / "last.pt")["processes"]
    assert later[0] == before and len(later) == 2


def test_a_resumed_run_learns_at_its_own_train_lr_not_the_saved_runs(tmp_path, tiny_cfg):
    first = tmp_path / "a" / "checkpoints" / "last.pt"
    train(tiny_cfg("train.episodes=4"), tmp_path / "a")
    assert load_checkpoint(first)["optimizer"]["param_groups"][0]["lr"] == 1e-3
    train(tiny_cfg("train.episodes=8", "train.lr=0.0001", f"train.resume={first}"),
          tmp_path / "b")
    saved = load_checkpoint(tmp_path / "b" / "checkpoints" / "last.pt")
    assert [g["lr"] for g in saved["optimizer"]["param_groups"]] == [1e-4]
    steps = saved["optimizer"]["state"][0]["step"]  # Adam's moments carried on, not reset
    assert steps > load_checkpoint(first)["optimizer"]["state"][0]["step"]


def test_sigkill_then_resume_loses_at_most_checkpoint_every(tmp_path, tiny_cfg, tiny_overrides):
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "covrl.cli.train", *tiny_overrides(), "train.episodes=400",
           "train.checkpoint_every=2", "logger=csv", f"hydra.run.dir={run}"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt = run / "checkpoints" / "last.pt"
    _wait_for_checkpoint(ckpt, 4, proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    saved = load_checkpoint(ckpt)  # never a torn file
    logged = (run / "logs" / "train" / "scalars" / "time" / "fps.csv").read_text().split()
    assert len(logged) - saved["iteration"] <= 2  # at most checkpoint_every iterations lost
    (run / "checkpoints" / ".last.pt.1.tmp").write_bytes(b"torn")  # as a kill mid-write leaves
    short = ["train.episodes=" + str(4 * (saved["iteration"] + 1)), "logger=csv"]
    result = train(tiny_cfg(*short), run)  # picks up run/checkpoints/last.pt by itself
    assert result["iterations"] == saved["iteration"] + 1
    assert not list(run.glob("checkpoints/.*.tmp"))  # the killed writers' temporaries are gone


def _wait_for_checkpoint(ckpt, iteration: int, proc=None, stop=None, seconds: float = 120):
    """Until ``ckpt`` holds ``iteration``; fails if ``proc`` exits or time runs out first.
    Returns False, without waiting more, once ``stop`` (an Event) is set."""
    deadline = time.time() + seconds
    while not (ckpt.exists() and load_checkpoint(ckpt)["iteration"] >= iteration):
        if stop is not None and stop.is_set():
            return False
        assert proc is None or proc.poll() is None, f"training exited with {proc.returncode}"
        assert time.time() < deadline, f"no checkpoint of iteration {iteration} in {seconds} s"
        time.sleep(0.2)
    return True


def test_a_first_signal_only_asks_and_a_second_interrupts():
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with StopRequest() as stop:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)  # the handler runs in the main thread, between bytecodes
        assert stop and stop.signum == signal.SIGTERM
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
    assert {s: signal.getsignal(s) for s in before} == before  # handlers given back


def test_ctrl_c_saves_a_checkpoint_that_resumes(tmp_path, tiny_cfg):
    ckpt = tmp_path / "checkpoints" / "last.pt"
    done = threading.Event()
    ctrl_c = threading.Thread(daemon=True, target=lambda: _wait_for_checkpoint(
        ckpt, 2, stop=done) and os.kill(os.getpid(), signal.SIGINT))
    ctrl_c.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            train(tiny_cfg("train.episodes=4000", "logger=csv"), tmp_path)
    finally:
        done.set()
        ctrl_c.join()
    saved = load_checkpoint(ckpt)["iteration"]
    assert saved >= 2 and not (tmp_path / "results.json").exists()
    result = train(tiny_cfg(f"train.episodes={4 * (saved + 1)}", "logger=csv"), tmp_path)
    assert result["iterations"] == saved + 1


def test_sigterm_ends_a_multirun_after_the_checkpoint(tmp_path, tiny_overrides):
    """A scheduler's TERM stops the whole sweep process, not just its current run: the run
    has its checkpoint, and the sweep's next run never starts."""
    sweep = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "covrl.cli.train", "-m", *tiny_overrides(), "train.episodes=4000",
           "train.seed=0,1", "logger=csv", f"hydra.sweep.dir={sweep}",
           "hydra.sweep.subdir=${train.seed}"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt = sweep / "0" / "checkpoints" / "last.pt"
    try:
        _wait_for_checkpoint(ckpt, 2, proc)
        os.kill(proc.pid, signal.SIGTERM)
        assert proc.wait(timeout=60) == -signal.SIGTERM
    finally:
        proc.kill()
    assert load_checkpoint(ckpt)["iteration"] >= 2
    assert not (sweep / "0" / "results.json").exists()
    assert not (sweep / "1").exists()


def test_evaluate_a_checkpoint_without_retraining(tmp_path, tiny_cfg):
    train(tiny_cfg(), tmp_path)
    policy, run_cfg = policy_from_checkpoint(load_checkpoint(tmp_path / "checkpoints/last.pt"))
    again = evaluate(policy, run_cfg.env, run_cfg.eval, progress=False)
    original = json.loads((tmp_path / "results.json").read_text())
    assert again["mean_awareness"] == pytest.approx(original["mean_awareness"])
    assert again["connectivity_score"] == pytest.approx(original["connectivity_score"])
    out = tmp_path / "re"
    subprocess.run([sys.executable, "-m", "covrl.cli.evaluate",
                    f"checkpoint={tmp_path / 'checkpoints/last.pt'}", f"output={out}",
                    "eval.gif=false", "eval.episodes=2", "device=cpu", "threads=1",
                    f"hydra.run.dir={tmp_path / 'hydra'}"],
                   check=True,
                   capture_output=True)
    written = json.loads((out / "evaluation.json").read_text())
    assert written["mean_awareness"] == pytest.approx(original["mean_awareness"])


def test_a_shared_policy_trained_on_n_runs_on_m(tmp_path, tiny_cfg):
    """Trained with 3 agents, evaluated with 2 and 5 (the CLI: env.n_agents=M)."""
    train(tiny_cfg("model.share_params=true", "env.shield=true"), tmp_path)
    saved = load_checkpoint(tmp_path / "checkpoints/last.pt")
    for m in (2, 5):
        policy, run_cfg = policy_from_checkpoint(saved, env_overrides={"n_agents": m})
        assert run_cfg.env.n_agents == m
        result = evaluate(policy, run_cfg.env, run_cfg.eval, progress=False)
        assert len(result["per_episode"]["best_agent"]) == run_cfg.eval.episodes
        assert result["connectivity_score"] == 100.0  # the shield holds at any N
    out = tmp_path / "m4"
    subprocess.run([sys.executable, "-m", "covrl.cli.evaluate",
                    f"checkpoint={tmp_path / 'checkpoints/last.pt'}", f"output={out}",
                    "env.n_agents=4", "eval.gif=false", "threads=1",
                    f"hydra.run.dir={tmp_path / 'hydra'}"], check=True, capture_output=True)
    written = json.loads((out / "evaluation.json").read_text())
    assert written["env_overrides"] == {"n_agents": 4}
    assert written["config"]["env"]["n_agents"] == 4


def test_a_per_agent_policy_on_another_n_fails_with_the_reason(tmp_path, tiny_cfg):
    train(tiny_cfg(), tmp_path)  # model.share_params=false: one network per agent
    saved = load_checkpoint(tmp_path / "checkpoints/last.pt")
    with pytest.raises(ValueError, match=r"n_agents.*3 -> 5.*one network per agent.*"
                                         r"share_params=true"):
        policy_from_checkpoint(saved, env_overrides={"n_agents": 5})
    with pytest.raises(ValueError, match=r"grid_size.*shaped for the inputs"):
        policy_from_checkpoint(saved, env_overrides={"grid_size": [7, 7]})


def test_a_heterogeneous_team_trains_from_the_command_line(tmp_path, tiny_cfg):
    """sigma_i and beta_i as lists on the command line (Hydra), through to the results."""
    cfg = tiny_cfg("env.sensing_radius=[1.0,1.5,2.0]", "env.beta=[1.0,0.5,2.0]")
    result = train(cfg, tmp_path)
    assert result["config"]["env"]["sensing_radius"] == [1.0, 1.5, 2.0]
    with pytest.raises(ValueError, match=r"sensing_radius.*list of n_agents=3"):
        train(tiny_cfg("env.sensing_radius=[1.0,1.5]"), tmp_path / "bad")


def test_the_evaluation_counts_only_cells_without_obstacles():
    from covrl.evaluation.rollout import summarise

    stats = {"z_mean": torch.full((1, 4, 1), 0.5), "z_final": torch.tensor([[[0.0, 0.9, 1.0]]]),
             "revisit_age": torch.tensor([[[9.0, 1.0, 2.0]]]),
             "n_clusters": torch.ones(1, 4, dtype=torch.long), "lambda2": torch.zeros(1, 4),
             "alive": torch.ones(1, 4, 1, dtype=torch.bool),
             "collided": torch.zeros(1, 4, 1, dtype=torch.bool), "reward": torch.zeros(1, 4, 1)}
    result = summarise(stats, 1, free=torch.tensor([False, True, True]))  # cell 0 blocked
    assert result["min_awareness"] == pytest.approx(0.9)
    assert result["revisit_interval"] == pytest.approx(1.5)
    assert result["cells_above_0.9"] == pytest.approx(0.5)


def test_a_residual_run_starts_as_its_prior_and_first_trains_only_its_critic(tmp_path,
                                                                            tiny_cfg):
    """recipe=formation_residual_v1: with a bonus no network logit can outweigh, the trained
    policy scores exactly what the formation sweep scores; and in the first
    train.critic_only_iterations (5) iterations only the critic learns, so after 2 the
    actor's weights are still its initial ones."""
    from covrl.cli.baseline import run as run_baseline
    from covrl.learning.policy import make_actor

    cfg = tiny_cfg("recipe=formation_residual_v1", "model.prior_logit=1000")
    result = train(cfg, tmp_path / "residual")
    assert result["recipe"] == "formation_residual_v1" and result["iterations"] == 2
    formation = run_baseline(tiny_cfg("baseline=formation", "env.shield=true",
                                      name="baseline"), tmp_path / "formation")
    assert result["mean_awareness"] == pytest.approx(formation["mean_awareness"], abs=1e-6)
    assert result["connectivity_score"] == formation["connectivity_score"] == 100.0

    cfg = tiny_cfg("recipe=formation_residual_v1")  # a bonus of 3: the actor's gradients are not 0
    train(cfg, tmp_path / "bonus3")
    torch.manual_seed(cfg.train.seed)  # the initial actor, as train_and_evaluate builds it
    initial = make_actor(make_train_env(cfg), cfg.model, "cpu").state_dict()
    saved = torch.load(tmp_path / "bonus3" / "checkpoints" / "last.pt",
                       weights_only=False)["actor"]
    assert initial.keys() == saved.keys()
    assert all(torch.equal(initial[k], saved[k]) for k in initial)
