"""The training loop: PPO (IPPO or MAPPO) on the coverage env, then the Table I evaluation.

Reads top to bottom like TorchRL's ``sota-implementations/multiagent/mappo_ippo.py``: env,
actor, critic, collector, loss, loop. One iteration collects one episode in each of
``train.num_envs`` envs, so ``train.episodes`` is the paper's episode count.
"""

from __future__ import annotations

import gc
import time
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from torchrl.record.loggers import CSVLogger, TensorboardLogger
from tqdm import tqdm

from covrl.envs.rewards import REWARD_TERMS
from covrl.evaluation.rollout import evaluate
from covrl.learning.algorithms import (
    LEARNING_REWARD,
    make_critic,
    make_loss,
    make_optimizer,
)
from covrl.learning.checkpoint import TrainingCheckpoint
from covrl.learning.collectors import WorkerLost, Workers, make_collector, make_train_env
from covrl.learning.imitation import dagger
from covrl.learning.interrupt import StopRequest
from covrl.learning.models.gnn import retarget
from covrl.learning.policy import RolloutPolicy, make_actor
from covrl.learning.selection import Selection
from covrl.metrics import connectivity_score
from covrl.runs import run_once

LOSS_TERMS = ("loss_objective", "loss_critic", "loss_entropy")
REWARD = ("next", "agents", "reward")  # eq. (8), as the env gives it and the logs show it


def episode_metrics(data: TensorDictBase) -> dict[str, float]:
    """What one iteration's episodes did: ``data`` is ``[num_envs, max_steps]``, one episode
    of each env."""
    nxt = data["next"]
    n_agents = nxt["agents"].shape[-1]
    reward = data.get(REWARD).sum(1)[..., 0].mean(0)  # [N], each agent's episode reward
    metrics = {f"episode_reward/agent_{i}": float(r) for i, r in enumerate(reward)}
    metrics["episode_reward/mean"] = float(reward.mean())
    for term in REWARD_TERMS:
        per_episode = nxt["agents", "info", term].sum(1).mean()
        metrics[f"reward_terms/{term}"] = float(per_episode)
    metrics["awareness/mean_Z"] = float(nxt["agents", "mean_z"].mean())
    metrics["connectivity/fraction_connected"] = float(nxt["connected"].float().mean())
    n_alive = nxt["agents", "alive"][..., 0].sum(-1)
    metrics["connectivity/xi"] = float(connectivity_score(nxt["n_clusters"][..., 0], n_agents,
                                                          n_alive).mean())
    metrics["connectivity/mean_lambda2"] = float(nxt["lambda2"].mean())
    return metrics


def rows(data: TensorDictBase, index: torch.Tensor) -> TensorDictBase:
    """The rows ``index`` of ``data`` (its first dim), nested tensordicts included, each
    tensor copied with ``index_select``: 0.76 ms a minibatch of 500 at N = 4 where
    ``data[index]`` (advanced indexing, what TorchRL's replay buffer runs) took 1.6 ms."""
    out = data.empty(batch_size=torch.Size([index.numel(), *data.batch_size[1:]]))
    for key, value in data.items():
        out.set(key, rows(value, index) if isinstance(value, TensorDictBase)
                else value.index_select(0, index))
    return out


def minibatches(frames: TensorDictBase, size: int, epochs: int):
    """``epochs`` passes over ``frames`` ``[F]`` in random minibatches of ``size``, without
    replacement, as TorchRL's ``SamplerWithoutReplacement`` draws them from the same generator
    (one ``torch.randperm`` an epoch, taken in order); a last, shorter one is left out. It
    replaces a replay buffer, which copied the batch into its storage and took 2.1 ms a
    minibatch to 0.76 here (``docs/performance.md``)."""
    n = frames.shape[0]
    for _ in range(epochs):
        for index in torch.randperm(n, device=frames.device).split(size)[:n // size]:
            yield rows(frames, index)


def values_of_states(critic, data: TensorDictBase) -> None:
    """The critic's values of the states and of the next states of ``data`` ``[B, T]``,
    which the estimator reads (:func:`covrl.learning.algorithms.make_loss`); its own call
    stacks both into one batch first, a copy of every observation that took a third of its
    time. A step's next state is the state of the step after it unless its episode ended
    there (the collector writes ``step_mdp`` of one into the other), so the critic runs on
    the states, then on the next states only of the steps that end an episode or the batch:
    one pass over the batch, not two."""
    key = critic.out_keys[0]
    value = critic(data).get(key)
    nxt = data.get("next")
    ends = nxt.get("done").reshape(data.shape).clone()
    ends[:, -1] = True
    next_value = torch.empty_like(value)
    next_value[:, :-1] = value[:, 1:]
    at = ends.nonzero(as_tuple=True)
    next_value[at] = critic(nxt[at].select(*critic.in_keys)).get(key)
    nxt.set(key, next_value)


def ppo_update(loss_module, optim, data: TensorDictBase, train_cfg,
               actor_learns: bool = True) -> TensorDictBase:
    """GAE on one batch (on its reward times ``train.reward_scale``, which it adds to the batch
    as ``LEARNING_REWARD``), then ``epochs`` passes of clipped-PPO minibatch steps; returns the
    mean of each loss term (and the gradient norm) over the minibatches. Without
    ``actor_learns`` only the critic's term is minimised (the first iterations of a residual
    actor, ``train.critic_only_iterations``)."""
    terms = LOSS_TERMS if actor_learns else ("loss_critic",)
    data.set(("next", *LEARNING_REWARD), data.get(REWARD) * train_cfg.reward_scale)
    with torch.no_grad():
        values_of_states(loss_module.critic_network, data)
        loss_module.value_estimator(data)
    frames = data.exclude("next").reshape(-1)  # with GAE done the loss reads no next state
    size = min(train_cfg.minibatch_size, frames.numel())
    losses = []
    for batch in minibatches(frames, size, train_cfg.epochs):
        loss_vals = loss_module(batch)
        loss = sum(loss_vals[k] for k in terms)
        loss.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(loss_module.parameters(),
                                                   train_cfg.max_grad_norm)
        optim.step()
        optim.zero_grad()
        losses.append(loss_vals.detach().set("grad_norm", grad_norm))
    return torch.stack(losses).mean()


def make_logger(cfg, run_dir: Path):
    if cfg.logger.backend == "csv":
        return CSVLogger(exp_name="train", log_dir=str(run_dir / "logs"))
    return TensorboardLogger(exp_name="train", log_dir=str(run_dir / "tb"))


def log_iteration(logger, bar, data: TensorDictBase, losses: TensorDictBase, frames: int,
                  seconds: tuple[float, float]) -> None:
    """Scalars of one iteration to the logger, a summary to the progress bar."""
    collect, update = seconds
    metrics = episode_metrics(data)
    metrics.update({f"loss/{key}": float(value) for key, value in losses.items()})
    metrics.update({"time/collect_seconds": collect, "time/update_seconds": update,
                    "time/fps": data.numel() / (collect + update)})
    for key, value in metrics.items():
        logger.log_scalar(key, value, step=frames)
    bar.update(data.numel())
    bar.set_postfix(fps=f"{metrics['time/fps']:.0f}",
                    reward=f"{metrics['episode_reward/mean']:.0f}",
                    Z=f"{metrics['awareness/mean_Z']:.3f}",
                    conn=f"{metrics['connectivity/fraction_connected']:.2f}")


def dagger_episodes(train_cfg) -> int:
    """A run's DAgger episodes: one in each of ``train.num_envs`` envs a round, in each of
    its configurations."""
    return train_cfg.dagger_iterations * train_cfg.num_envs * max(len(train_cfg.configs), 1)


def task_configs(cfg) -> list:
    """The configs DAgger labels in: ``cfg`` with each of ``train.configs``'s env overrides,
    or ``cfg`` alone."""
    return [OmegaConf.merge(cfg, {"env": c}) for c in cfg.train.configs] or [cfg]


def iterations(train_cfg) -> int:
    """A run's PPO iterations: each collects one episode in each of ``train.num_envs`` envs."""
    return train_cfg.episodes // train_cfg.num_envs


def train(cfg: DictConfig, run_dir: Path) -> dict:
    """Train, checkpoint, evaluate; returns (and writes) the ``results.json`` payload. ``cfg``
    as :func:`covrl.config.validate` accepts it (``covrl-train`` checks it first).

    A run dir that already holds ``results.json`` is done (:func:`covrl.runs.run_once`);
    one that holds a checkpoint is resumed.
    """
    return run_once(cfg, run_dir, cfg.algo.name, lambda: train_and_evaluate(cfg, Path(run_dir)))


def train_and_evaluate(cfg: DictConfig, run_dir: Path) -> dict:
    """The PPO loop of TorchRL's multi-agent recipe, then the Table I evaluation."""
    device = cfg.device
    torch.manual_seed(cfg.train.seed)
    env = make_train_env(cfg)
    actor = make_actor(env, cfg.model, device)
    critic = make_critic(env, cfg.model, cfg.algo, device)
    loss_module = make_loss(actor, critic, env, cfg.algo, cfg.train, device)
    optim = make_optimizer(loss_module.parameters(), cfg.train.lr)
    selection = Selection(cfg, actor, device, iterations(cfg.train), compile=env.step_compiled)
    checkpoint = TrainingCheckpoint(run_dir / "checkpoints" / "last.pt", cfg, env,
                                    actor, loss_module, optim, selection)
    iteration, frames = checkpoint.restore(cfg.train.resume)
    logger = make_logger(cfg, run_dir)
    if cfg.train.dagger_iterations and frames == 0:  # a resumed run has done its DAgger
        envs = [make_train_env(c, maps=("z", "awareness")) for c in task_configs(cfg)]
        frames, checkpoint.imitation = dagger(envs, actor, cfg, logger, run_dir / "dagger")
        retarget(actor, env)  # its constants: the run's own env's
        checkpoint.save(iteration, frames)

    frames_per_batch = cfg.train.num_envs * cfg.env.max_steps
    total_frames = (cfg.train.episodes + dagger_episodes(cfg.train)) * cfg.env.max_steps
    remaining = max(total_frames - frames, frames_per_batch)
    if cfg.train.collectors == 1:  # the actor for rollouts, compiled with the step
        policy = RolloutPolicy(actor, compile=env.step_compiled)
        collector = make_collector(env, policy, frames_per_batch, remaining, device)
    else:
        collector = Workers(cfg, RolloutPolicy(actor), remaining, iteration)
    bar = tqdm(total=total_frames, initial=frames, unit="frame", desc=cfg.algo.name)
    first = iteration  # of this process: a resumed run starts later
    tick = time.perf_counter()
    with StopRequest() as stop:
        try:
            for data in collector if frames < total_frames else ():
                collected = time.perf_counter()
                # a residual actor starts as its prior, an imitated one as its teacher's
                # student: the critic learns its values first
                starts_trained = cfg.model.prior is not None or cfg.train.dagger_iterations
                actor_learns = not starts_trained or \
                    iteration >= cfg.train.critic_only_iterations
                losses = ppo_update(loss_module, optim, data, cfg.train, actor_learns)
                collector.update_policy_weights_()
                iteration, frames = iteration + 1, frames + data.numel()
                if iteration == first + 1:  # what exists after the first, which compiled,
                    gc.freeze()  # lives to the end: full collections need not walk it
                log_iteration(logger, bar, data, losses, frames,
                              (collected - tick, time.perf_counter() - collected))
                if selection.due(iteration):
                    logger.log_scalar("validation/mean_awareness", selection(iteration),
                                      step=frames)
                if iteration % cfg.train.checkpoint_every == 0:
                    checkpoint.save(iteration, frames)
                if stop:  # asked during this iteration: its update is done, so stop here
                    break
                tick = time.perf_counter()
        except KeyboardInterrupt:  # a second signal, at once: the save may hold part of an update
            if not stop:
                raise
        except WorkerLost as lost:  # between updates: the checkpoint holds the last one whole
            checkpoint.save(iteration, frames)
            raise WorkerLost(f"{lost}; the run stopped after iteration {iteration}, its "
                             f"checkpoint resumes it: train.resume={checkpoint.path}") from lost
        finally:
            collector.shutdown()
            gc.unfreeze()  # collectable again: a multirun trains its next run in this process
    checkpoint.save(iteration, frames)
    bar.close()
    if stop:
        print(f"\ninterrupted: checkpoint at {checkpoint.path} (iteration {iteration}); "
              f"resume with train.resume={checkpoint.path}", flush=True)
        flush = getattr(logger.experiment, "flush", None)  # TensorBoard buffers its events
        if flush is not None:
            flush()
        stop.end()

    selection.apply()  # the selected actor, where the run selects one
    # eager: one evaluation of eval.episodes envs would not pay back compiling a new shape
    result = evaluate(RolloutPolicy(actor.eval()), cfg.env, cfg.eval, device, run_dir)
    return {**result, **selection.summary(), **checkpoint.imitation, "recipe": cfg.recipe,
            "frames": frames, "iterations": iteration,
            "dagger_episodes": dagger_episodes(cfg.train)}
