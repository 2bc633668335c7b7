"""Who steps the training's envs: this process (``train.collectors=1``), or ``K`` workers,
each stepping its own ``num_envs / K`` envs with the current policy (``collectors=K``):
processes on this machine (``train.collector_backend=process``, TorchRL's
``MultiSyncCollector``) or Ray actors, on this machine or a cluster
(``collector_backend=ray``, TorchRL's ``RayCollector``). Either way the loop gets one
``[num_envs, max_steps]`` batch an iteration, one episode of every env, and sends the
updated weights to every worker after each update (``update_policy_weights_``).

A worker's envs draw their start states from a seed of their own (:func:`worker_seed`), so a
run over K workers sees other start states than the run in one process, from the same
distribution; and a worker that dies ends the run with a :class:`WorkerLost` that says how
to resume it from its checkpoint.
"""

from __future__ import annotations

import gc
from functools import partial

import numpy as np
import torch
from omegaconf import OmegaConf
from torchrl.collectors import Collector, MultiSyncCollector

from covrl.envs import CoverageEnv
from covrl.envs.coverage import MAPS, env_kwargs
from covrl.learning.algorithms import critic_reads_state
from covrl.learning.seeds import env_seed, seeds_of

BACKENDS = ("process", "ray")


class WorkerLost(RuntimeError):
    """A collector worker died during an iteration (killed, out of memory, its node gone)."""


def make_train_env(cfg, maps=()) -> CoverageEnv:
    """The training env, with no transforms (each costs a pass over the step's tensordict at
    every step): the maps the model does not read are not written (the logs read ``mean_z``),
    the episode reward is summed from the batch and the reward scaled for GAE in
    :func:`covrl.learning.loop.ppo_update`. ``env.compile=auto`` compiles the step at any batch
    size here: a training run steps the same shape ``episodes * max_steps / num_envs`` times
    (25,000 for the paper), so the seconds of compiling always pay. ``maps``: more maps to
    output (DAgger's teacher reads ``z`` and ``awareness``)."""
    compile_choice = True if cfg.env.compile == "auto" else cfg.env.compile
    seeds = seeds_of(cfg.train)  # side by side (covrl.learning.seeds): num_envs each
    return CoverageEnv(num_envs=cfg.train.num_envs * len(seeds), seed=env_seed(seeds),
                       device=cfg.device,
                       maps=[k for k in MAPS if k in cfg.model.inputs or k in maps],
                       global_state=critic_reads_state(cfg.model, cfg.algo),
                       **env_kwargs(cfg.env, compile=compile_choice))


def worker_seed(seed: int, worker: int, iteration: int) -> int:
    """The env seed of ``worker`` in a run of ``seed`` that starts (or resumes) at
    ``iteration``: distinct for every triple, so no two workers, and no resumed run, replay
    another's start states."""
    return int(np.random.SeedSequence([seed, worker, iteration]).generate_state(1)[0])


def worker_env(cfg: dict, worker: int, workers: int, iteration: int,
               threads: int) -> CoverageEnv:
    """The envs of ``worker``, built where it runs (a process or a Ray actor) from ``cfg`` as a
    plain container: ``train.num_envs / workers`` of them, ``threads`` torch threads."""
    torch.set_num_threads(threads)
    cfg = OmegaConf.create(cfg)
    cfg.train.num_envs //= workers
    cfg.train.seed = worker_seed(cfg.train.seed, worker, iteration)
    return make_train_env(cfg)


def make_collector(env, policy, frames_per_batch: int, total_frames: int, device) -> Collector:
    """One episode of every env of ``env`` per batch, in this process. ``return_same_td``: the
    loop is done with each batch (the update reads it in place) before the next is collected,
    so the collector's copy of its whole batch every iteration (one more rollout in memory,
    ~20% of collection time) is not needed.
    ``track_traj_ids=False``: GAE finds the episodes' ends by their done flags, and nothing
    reads the trajectory ids the collector would update at every step."""
    return Collector(env, policy, frames_per_batch=frames_per_batch, total_frames=total_frames,
                     device=device, storing_device=device, return_same_td=True,
                     track_traj_ids=False, auto_register_policy_transforms=False)


class Workers:
    """``K`` workers' collection as one collector: iterating gives ``[num_envs, max_steps]``
    batches, ``update_policy_weights_`` sends the policy's weights to every worker,
    ``shutdown`` ends them. The policy runs eager in the workers (a compiled function does not
    travel to another process); each worker's step compiles as the run's would."""

    def __init__(self, cfg, policy, total_frames: int, iteration: int):
        self.backend, self.workers = cfg.train.collector_backend, cfg.train.collectors
        self.max_steps = cfg.env.max_steps
        frames = cfg.train.num_envs * cfg.env.max_steps
        threads = max(1, torch.get_num_threads() // self.workers)
        container = OmegaConf.to_container(cfg, resolve=True)
        make_envs = [partial(worker_env, container, k, self.workers, iteration, threads)
                     for k in range(self.workers)]
        if self.backend == "process":
            # num_threads: this process keeps its threads for the update, which never runs
            # while the workers step
            self.collector = MultiSyncCollector(
                make_envs, policy, frames_per_batch=frames, total_frames=total_frames,
                device=cfg.device, storing_device=cfg.device, cat_results=0,
                num_threads=torch.get_num_threads(), num_sub_threads=threads,
                auto_register_policy_transforms=False)
        else:
            from torchrl.collectors.distributed import RayCollector

            # ray.init() joins the cluster RAY_ADDRESS names, or the one this process runs
            # in (a job of hydra/launcher=ray), or starts one on this machine
            self.collector = RayCollector(
                make_envs, policy, frames_per_batch=frames, total_frames=total_frames,
                sync=True, num_collectors=self.workers,
                collector_kwargs={"device": cfg.device, "storing_device": cfg.device,
                                  "track_traj_ids": False,
                                  "auto_register_policy_transforms": False},
                remote_configs={"num_cpus": threads},
                ray_init_config={"include_dashboard": False, "ignore_reinit_error": True})
            self.collector.update_policy_weights_(policy)  # binds the weights sent hereafter

    def __iter__(self):
        try:
            for data in self.collector:
                # a Ray batch stacks the workers' [num_envs / K, T] batches
                yield data.reshape(-1, self.max_steps) if data.ndim == 3 else data
        except Exception as error:
            lost = self.lost(error)
            if lost:
                raise WorkerLost(f"a collector worker ({self.backend} backend) died during "
                                 f"an iteration: {lost}") from error
            raise

    def lost(self, error: Exception) -> str | None:
        """What says a worker died, where ``error`` is that, else ``None``."""
        if self.backend == "process":
            dead = [f"worker {k} (exit code {p.exitcode})"
                    for k, p in enumerate(self.collector.procs)
                    if not p._closed and not p.is_alive()]
            failed = "At least one process failed" in str(error)
            return ", ".join(dead) or (str(error) if failed else None)
        from ray.exceptions import RayActorError

        return str(error).splitlines()[0] if isinstance(error, RayActorError) else None

    def update_policy_weights_(self) -> None:
        self.collector.update_policy_weights_()

    def shutdown(self) -> None:
        try:
            self.collector.shutdown()
        finally:
            # TorchRL 0.14's weight-sync scheme ends its queues in __del__; left to the
            # interpreter's exit, that starts a thread that never runs and the process hangs
            del self.collector
            gc.collect()
