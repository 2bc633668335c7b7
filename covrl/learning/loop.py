"""The training loop: PPO (IPPO or MAPPO) on the coverage env, then the Table I evaluation.

Reads top to bottom like TorchRL's ``sota-implementations/multiagent/mappo_ippo.py``: env,
actor, critic, collector, loss, loop. One iteration collects one episode in each of
``train.num_envs`` envs, so ``train.episodes`` is the paper's episode count.
"""

from __future__ import annotations

import gc
import json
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
from covrl.learning.checkpoint import TrainingCheckpoint, save_policy
from covrl.learning.collectors import WorkerLost, Workers, make_collector, make_train_env
from covrl.learning.imitation import dagger
from covrl.learning.interrupt import StopRequest
from covrl.learning.models.gnn import retarget
from covrl.learning.policy import RolloutPolicy, make_actor
from covrl.learning.seeds import clip_grad_norm, seeds_of, stack, unstack
from covrl.learning.selection import Selection
from covrl.metrics import connectivity_score
from covrl.runs import RESULTS, finish, run_once, stopwatch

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


def minibatches(frames: TensorDictBase, size: int, epochs: int, generators=(None,)):
    """``epochs`` passes over ``frames`` ``[F]`` in random minibatches of ``size``, without
    replacement, as TorchRL's ``SamplerWithoutReplacement`` draws them from the same generator
    (one ``torch.randperm`` an epoch, taken in order); a last, shorter one is left out. It
    replaces a replay buffer, which copied the batch into its storage and took 2.1 ms a
    minibatch to 0.76 here (``docs/performance.md``).

    With S ``generators`` (seeds side by side, :mod:`covrl.learning.seeds`) ``frames`` is S
    seeds' ``[S * F]``, seed-major, and each minibatch ``[S, size]``: each seed's from its
    own frames, drawn by its own generator (``None``: torch's default one)."""
    seeds = len(generators)
    n = frames.shape[0] // seeds
    offsets = torch.arange(seeds, device=frames.device).unsqueeze(1) * n
    for _ in range(epochs):
        order = torch.stack([torch.randperm(n, generator=g, device=frames.device)
                             for g in generators]) + offsets  # [S, n]
        for index in order.split(size, dim=1)[:n // size]:
            if seeds == 1:
                yield rows(frames, index[0])
            else:
                yield rows(frames, index.reshape(-1)).reshape(seeds, size)


def values_of_states(critic, data: TensorDictBase, seeds: int = 1) -> None:
    """The critic's values of the states and of the next states of ``data`` ``[B, T]``,
    which the estimator reads (:func:`covrl.learning.algorithms.make_loss`); its own call
    stacks both into one batch first, a copy of every observation that took a third of its
    time. A step's next state is the state of the step after it unless its episode ended
    there (the collector writes ``step_mdp`` of one into the other), so the critic runs on
    the states, then on the next states only of the steps that end an episode or the batch:
    one pass over the batch, not two. With ``seeds`` side by side (``B = S * num_envs``) the
    steps that end an episode in any seed's envs are taken in every seed's, so that each seed
    gives the stacked critic as many."""
    key = critic.out_keys[0]
    value = critic(data).get(key)
    nxt = data.get("next")
    ends = nxt.get("done").reshape(data.shape).clone()
    ends[:, -1] = True
    if seeds > 1:
        ends = ends.unflatten(0, (seeds, -1)).any(0).repeat(seeds, 1)
    next_value = torch.empty_like(value)
    next_value[:, :-1] = value[:, 1:]
    at = ends.nonzero(as_tuple=True)
    next_value[at] = critic(nxt[at].select(*critic.in_keys)).get(key)
    nxt.set(key, next_value)


def ppo_update(loss_module, optim, data, train_cfg, actor_learns: bool = True,
               generators=(None,), envs=None) -> TensorDictBase:
    """GAE on one batch (on its reward times ``train.reward_scale``, which it adds to the batch
    as ``LEARNING_REWARD``), then ``epochs`` passes of clipped-PPO minibatch steps; returns the
    mean of each loss term (and the gradient norm) over the minibatches. Without
    ``actor_learns`` only the critic's term is minimised (the first iterations of a residual
    actor, ``train.critic_only_iterations``).

    ``loss_module``, ``data`` and ``envs`` may be lists, one entry a configuration
    (``train.mixed_configs``): GAE on each batch with the critic's constants set to its env's,
    and each step minimises the mean over the configurations of their losses on one minibatch
    of each (``train.minibatch_size / K`` frames each, so a step sees as many frames as one).

    With S ``generators`` the batch is S seeds' side by side (:mod:`covrl.learning.seeds`):
    each seed's minibatches from its own frames by its own generator, each loss term the mean
    over a seed's frames, their sum over the seeds minimised (no seed's term reaches another
    seed's weights), each seed's gradient clipped on its own; the loss terms and gradient
    norms returned are ``[S]`` (the loss's other outputs, which mix the seeds, are not)."""
    several = isinstance(data, list)
    modules, batches = (loss_module, data) if several else ([loss_module], [data])
    seeds, k = len(generators), len(batches)
    terms = LOSS_TERMS if actor_learns else ("loss_critic",)
    streams = []  # each configuration's minibatches
    for i, (module, batch) in enumerate(zip(modules, batches, strict=True)):
        if several:
            retarget(module.critic_network, envs[i])
        batch.set(("next", *LEARNING_REWARD), batch.get(REWARD) * train_cfg.reward_scale)
        with torch.no_grad():
            values_of_states(module.critic_network, batch, seeds)
            module.value_estimator(batch)
        frames = batch.exclude("next").reshape(-1)  # with GAE done the loss reads no next state
        size = min(train_cfg.minibatch_size // k, frames.numel() // seeds)
        streams.append(minibatches(frames, size, train_cfg.epochs, generators))
    losses = []
    for step in zip(*streams, strict=True):  # as many of each: the same frames, sizes
        loss, parts = 0, []
        for module, batch in zip(modules, step, strict=True):
            loss_vals = module(batch)  # each configuration's constants: its loss's own
            if seeds > 1:  # each seed's mean of each term (the loss reduced nothing)
                loss_vals = loss_vals.named_apply(
                    lambda name, v: v.reshape(seeds, -1).mean(1) if name.startswith("loss_")
                    else v)
            loss = loss + sum(loss_vals[t].sum() for t in terms) / k
            parts.append(loss_vals.detach())
        loss.backward()
        grad_norm = clip_grad_norm(list(modules[0].parameters()), train_cfg.max_grad_norm,
                                   seeds)
        optim.step()
        optim.zero_grad()
        losses.append(mean_of(parts).set("grad_norm", grad_norm))
    if seeds == 1:
        return torch.stack(losses).mean()
    # the loss's other outputs (clip fraction, entropy, ESS ...) are over all seeds at once
    per_seed = [k for k, v in losses[0].items() if v.shape == (seeds,)]
    return torch.stack([part.select(*per_seed) for part in losses]).apply(
        lambda v: v.mean(0), batch_size=[])


def mean_of(parts: list[TensorDictBase]) -> TensorDictBase:
    """The mean of each entry over ``parts`` (one loss output a configuration), or the one;
    an entry of another shape in each (one value an agent, N differing) is a mean of means."""
    if len(parts) == 1:
        return parts[0]
    out = parts[0].empty()
    for key in parts[0].keys(True, True):
        values = [part.get(key) for part in parts]
        if any(v.shape != values[0].shape for v in values):
            values = [v.mean() for v in values]
        out.set(key, torch.stack(values).mean(0))
    return out


def make_logger(cfg, run_dir: Path):
    if cfg.logger.backend == "csv":
        return CSVLogger(exp_name="train", log_dir=str(run_dir / "logs"))
    return TensorboardLogger(exp_name="train", log_dir=str(run_dir / "tb"))


def seed_part(td: TensorDictBase, seed: int, seeds: int) -> TensorDictBase:
    """Seed ``seed``'s part of ``td``: its envs' rows of a batch ``[S * num_envs, ...]``, or
    its entries of ``ppo_update``'s ``[S]`` losses; ``td`` itself for one seed."""
    if seeds == 1:
        return td
    if td.batch_dims == 0:
        return td.apply(lambda v: v[seed])
    return td.unflatten(0, (seeds, td.shape[0] // seeds))[seed]  # not -1: nested dims keep it


def log_iteration(loggers: list, bar, data: list[TensorDictBase], losses: TensorDictBase,
                  frames: int, seconds: tuple[float, float]) -> None:
    """Scalars of one iteration to each seed's logger (one logger a seed, its part of
    ``data`` and ``losses``), a summary to the progress bar (the seeds' mean). ``data``: the
    iteration's batches, one a configuration collected in; with several, each metric they
    share is their mean and each one's mean Z is ``awareness/mean_Z_config<k>``."""
    collect, update = seconds
    seeds, shown = len(loggers), []
    numel = sum(d.numel() for d in data)
    for seed, logger in enumerate(loggers):
        parts = [episode_metrics(seed_part(d, seed, seeds)) for d in data]
        metrics = {k: sum(p[k] for p in parts) / len(parts) for k in parts[0]
                   if all(k in p for p in parts)}
        if len(parts) > 1:
            metrics.update({f"awareness/mean_Z_config{k}": p["awareness/mean_Z"]
                            for k, p in enumerate(parts)})
        metrics.update({f"loss/{key}": float(value)
                        for key, value in seed_part(losses, seed, seeds).items()})
        metrics.update({"time/collect_seconds": collect, "time/update_seconds": update,
                        "time/fps": numel / seeds / (collect + update)})
        for key, value in metrics.items():
            logger.log_scalar(key, value, step=frames)
        shown.append(metrics)
    bar.update(numel)
    mean = {k: sum(m[k] for m in shown) / seeds for k in shown[0]}
    bar.set_postfix(fps=f"{numel / (collect + update):.0f}",
                    reward=f"{mean['episode_reward/mean']:.0f}",
                    Z=f"{mean['awareness/mean_Z']:.3f}",
                    conn=f"{mean['connectivity/fraction_connected']:.2f}")


def dagger_episodes(train_cfg) -> int:
    """A run's DAgger episodes: one in each of ``train.num_envs`` envs a round, in each of
    its configurations."""
    return train_cfg.dagger_iterations * train_cfg.num_envs * max(len(train_cfg.configs), 1)


def task_configs(cfg) -> list:
    """The configs DAgger labels in: ``cfg`` with each of ``train.configs``'s env overrides,
    or ``cfg`` alone."""
    return [OmegaConf.merge(cfg, {"env": c}) for c in cfg.train.configs] or [cfg]


def ppo_task_configs(cfg) -> list:
    """The configs PPO collects in and selection scores: :func:`task_configs`, then each of
    ``train.ppo_configs`` (configurations no teacher labels, e.g. teams whose labelling
    would cost the most)."""
    return task_configs(cfg) + [OmegaConf.merge(cfg, {"env": c})
                                for c in cfg.train.ppo_configs]


def ppo_envs(cfg, env) -> list:
    """The envs PPO collects in: ``env`` (the run's own), or with ``train.configs`` one of each
    of the K configurations of :func:`ppo_task_configs`; iteration ``i`` collects one episode
    in each env of configuration ``i mod K``, or with ``train.mixed_configs`` in each of
    ``train.num_envs / K`` envs of every configuration. A run without PPO episodes collects
    nowhere: ``[env]``."""
    if not (cfg.train.configs and cfg.train.episodes):
        return [env]
    tasks = ppo_task_configs(cfg)
    share = cfg.train.num_envs // len(tasks) if cfg.train.mixed_configs else cfg.train.num_envs
    return [make_train_env(OmegaConf.merge(c, {"train": {"num_envs": share}})) for c in tasks]


def retarget_all(modules, env, configurations: int) -> None:
    """Set the constants of ``modules`` (actor, critic) to ``env``'s when PPO trains on more
    than one configuration (:func:`covrl.learning.models.gnn.retarget`); one keeps its own."""
    if configurations > 1:
        for module in modules:
            retarget(module, env)


def iterations(train_cfg) -> int:
    """A run's PPO iterations: each collects one episode in each of ``train.num_envs`` envs."""
    return train_cfg.episodes // train_cfg.num_envs


def seed_config(cfg: DictConfig, seed: int) -> DictConfig:
    """``cfg`` as a single-seed run of ``seed`` has it: how each of ``train.seeds``' runs
    is labelled."""
    return OmegaConf.merge(cfg, {"train": {"seed": seed, "seeds": []}})


def networks(cfg: DictConfig, env, device) -> tuple[list, list]:
    """Each seed's actor and critic (:func:`~covrl.learning.seeds.seeds_of`), built as its
    single-seed run builds them: right after ``torch.manual_seed(seed)``."""
    actors, critics = [], []
    for seed in seeds_of(cfg.train):
        torch.manual_seed(seed)
        actors.append(make_actor(env, cfg.model, device))
        critics.append(make_critic(env, cfg.model, cfg.algo, device))
    return actors, critics


def train(cfg: DictConfig, run_dir: Path) -> dict:
    """Train, checkpoint, evaluate; returns (and writes) the ``results.json`` payload. ``cfg``
    as :func:`covrl.config.validate` accepts it (``covrl-train`` checks it first).

    A run dir that already holds ``results.json`` is done (:func:`covrl.runs.run_once`);
    one that holds a checkpoint is resumed. With ``train.seeds`` each seed's run is
    ``run_dir / "seed<s>"``, written as a single-seed run of it would write it, and the
    training of all of them resumes from ``run_dir``'s checkpoint; it returns the mean of the
    seeds' ``mean_awareness`` under that key and each seed's payload under ``results``.
    """
    run_dir = Path(run_dir)
    if not cfg.train.seeds:
        return run_once(cfg, run_dir, cfg.algo.name,
                        lambda: train_and_evaluate(cfg, [run_dir], run_dir)[0])
    dirs = [run_dir / f"seed{seed}" for seed in cfg.train.seeds]
    if not all((d / RESULTS).exists() for d in dirs):
        started = stopwatch()
        for seed, d, result in zip(cfg.train.seeds, dirs,
                                   train_and_evaluate(cfg, dirs, run_dir), strict=True):
            if result is not None:
                finish(seed_config(cfg, seed), d, cfg.algo.name, result, started)
    results = [json.loads((d / RESULTS).read_text()) for d in dirs]
    return {"mean_awareness": sum(r["mean_awareness"] for r in results) / len(results),
            "results": results}


def train_and_evaluate(cfg: DictConfig, run_dirs: list[Path], home: Path) -> list:
    """The PPO loop of TorchRL's multi-agent recipe, then the Table I evaluation of each seed's
    policy into its run dir (``run_dirs``, one a seed of :func:`~covrl.learning.seeds.seeds_of`;
    ``None`` for a seed whose dir already holds ``results.json``). The checkpoint (and
    DAgger's rounds) are ``home``'s; seeds side by side: :mod:`covrl.learning.seeds`."""
    device = cfg.device
    seeds = seeds_of(cfg.train)
    cfgs = [seed_config(cfg, seed) for seed in seeds] if cfg.train.seeds else [cfg]
    env = make_train_env(cfg)  # draws on its own generator, not torch's
    actors, critics = networks(cfg, env, device)  # each after torch.manual_seed(its seed)
    actor, critic = stack(actors), stack(critics)  # the seed's own where there is one
    envs = ppo_envs(cfg, env)
    losses = []  # one a configuration: its constants and value normaliser, the same weights
    for task_env in envs:
        retarget_all((actor, critic), task_env, len(envs))
        losses.append(make_loss(actor, critic, task_env, cfg.algo, cfg.train, device))
    optim = make_optimizer(losses[0].parameters(), cfg.train.lr)
    generators = ([torch.Generator(device).manual_seed(seed) for seed in seeds]
                  if len(seeds) > 1 else [None])  # of the minibatches; None: torch's default
    tasks = [t.env for t in ppo_task_configs(cfg)] if len(envs) > 1 else None  # selection's
    selections = [Selection(c, a, device, iterations(cfg.train), compile=env.step_compiled,
                            tasks=tasks) for c, a in zip(cfgs, actors, strict=True)]
    # seeds side by side: their list names it, so other lists in the same dir start their own
    name = "last.pt" if len(seeds) == 1 else f"seeds_{'_'.join(map(str, seeds))}.pt"
    checkpoint = TrainingCheckpoint(home / "checkpoints" / name, cfg, envs,
                                    actor, losses, optim, selections, generators)
    iteration, frames = checkpoint.restore(cfg.train.resume)
    loggers = [make_logger(c, d) for c, d in zip(cfgs, run_dirs, strict=True)]
    if cfg.train.dagger_iterations and frames == 0:  # a resumed run has done its DAgger
        labelling = [make_train_env(c, maps=("z", "awareness")) for c in task_configs(cfg)]
        frames, checkpoint.imitation = dagger(labelling, actor, cfg, loggers[0],
                                              home / "dagger")
        retarget(actor, env)  # its constants: the run's own env's
        checkpoint.save(iteration, frames)

    mixed = cfg.train.mixed_configs and len(envs) > 1  # every configuration each iteration
    frames_per_batch = cfg.env.max_steps * (  # of each seed, in each env of envs
        cfg.train.num_envs // len(envs) if mixed else cfg.train.num_envs)
    total_frames = (cfg.train.episodes + dagger_episodes(cfg.train)) * cfg.env.max_steps
    remaining = max(total_frames - frames, frames_per_batch)
    if cfg.train.collectors == 1:  # the actor for rollouts, compiled with the step
        collectors = []
        for task_env in envs:  # a collector runs its policy once when it is made
            retarget_all((actor,), task_env, len(envs))
            collectors.append(make_collector(
                task_env, RolloutPolicy(actor, compile=task_env.step_compiled),
                frames_per_batch * len(seeds), remaining * len(seeds), device))
    else:
        collectors = [Workers(cfg, RolloutPolicy(actor), remaining, iteration)]
    batches = [iter(collector) for collector in collectors]
    bar = tqdm(total=total_frames * len(seeds), initial=frames * len(seeds), unit="frame",
               desc=cfg.algo.name if len(seeds) == 1 else f"{cfg.algo.name}, seeds {seeds}")
    first = iteration  # of this process: a resumed run starts later
    tick = time.perf_counter()
    with StopRequest() as stop:
        try:
            while frames < total_frames:
                collecting = range(len(envs)) if mixed else [iteration % len(envs)]
                data = []  # one batch of each configuration collected in
                for task in collecting:
                    retarget_all((actor, critic), envs[task], len(envs))
                    data.append(next(batches[task]))
                collected = time.perf_counter()
                # a residual actor starts as its prior, an imitated one as its teacher's
                # student: the critic learns its values first
                starts_trained = cfg.model.prior is not None or cfg.train.dagger_iterations
                actor_learns = not starts_trained or \
                    iteration >= cfg.train.critic_only_iterations
                if mixed:
                    terms = ppo_update(losses, optim, data, cfg.train, actor_learns,
                                       generators, envs)
                else:
                    terms = ppo_update(losses[collecting[0]], optim, data[0], cfg.train,
                                       actor_learns, generators)
                for collector in collectors:
                    collector.update_policy_weights_()
                iteration = iteration + 1
                frames += sum(d.numel() for d in data) // len(seeds)
                if iteration == first + 1:  # what exists after the first, which compiled,
                    gc.freeze()  # lives to the end: full collections need not walk it
                log_iteration(loggers, bar, data, terms, frames,
                              (collected - tick, time.perf_counter() - collected))
                if selections[0].due(iteration):
                    unstack(actor, actors)  # each seed's actor, as its selection scores it
                    for logger, selection in zip(loggers, selections, strict=True):
                        logger.log_scalar("validation/mean_awareness" if tasks is None
                                          else "validation/score", selection(iteration),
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
            for collector in collectors:
                collector.shutdown()
            gc.unfreeze()  # collectable again: a multirun trains its next run in this process
    checkpoint.save(iteration, frames)
    bar.close()
    if stop:
        print(f"\ninterrupted: checkpoint at {checkpoint.path} (iteration {iteration}); "
              f"resume with train.resume={checkpoint.path}", flush=True)
        for logger in loggers:
            flush = getattr(logger.experiment, "flush", None)  # TensorBoard buffers its events
            if flush is not None:
                flush()
        stop.end()

    unstack(actor, actors)
    results = []
    for c, own, selection, run_dir in zip(cfgs, actors, selections, run_dirs, strict=True):
        if (run_dir / RESULTS).exists():  # evaluated before this process was interrupted
            results.append(None)
            continue
        selection.apply()  # the selected actor, where the run selects one
        retarget(own, env)  # the run's own constants (PPO's last iteration may be another's)
        if len(seeds) > 1:
            save_policy(run_dir / "checkpoints" / "last.pt", c, own, selection, iteration,
                        frames, checkpoint.path)
        # eager: one evaluation of eval.episodes envs would not pay back compiling a new shape
        result = evaluate(RolloutPolicy(own.eval()), c.env, c.eval, device, run_dir)
        results.append({**result, **selection.summary(), **checkpoint.imitation,
                        **checkpoint.earlier(),
                        "recipe": cfg.recipe, "frames": frames, "iterations": iteration,
                        "dagger_episodes": dagger_episodes(cfg.train),
                        **({"seeds_side_by_side": seeds} if len(seeds) > 1 else {})})
    return results
