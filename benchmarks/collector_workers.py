"""Frames/s of the training's collection in this process and over K collector workers.

At ``train.num_envs=B`` envs (64 by default; N = 4, 30x30, the paper's actor), one batch is
one 500-step episode of every env. Timed, each after one warm-up batch (which compiles the
step), over ``--batches`` batches:

- ``in process``: the collector ``covrl-train`` uses at ``train.collectors=1``
  (:func:`covrl.learning.collectors.make_collector`), compiled step and policy, torch's
  threads (2 on this machine);
- ``K process workers``: :class:`covrl.learning.collectors.Workers` over
  ``collector_backend=process`` with K = 1 and 2, each worker B / K envs on
  ``threads // K`` threads (1 each on 2 cores), its step compiled, its policy eager;
- ``2 process workers, B each``: two workers of B envs each (``train.num_envs=2B``), the way
  a run grows its batch with its workers;
- ``2 ray workers`` (``--ray``): B / 2 envs each, over Ray actors on a local Ray instance.

It prints frames/s of each and the ratios the target names (2 workers against 1, with the
same B split between them and with B each; and against the in-process collector), with the
load average at its start and end. Asserts nothing. The machine's speed moves between runs:
read the ratios of one run, and more than one run.

    .venv/bin/python benchmarks/collector_workers.py [--envs 64] [--batches 3] [--ray]
"""

from __future__ import annotations

import argparse
import os
import time

import torch

from covrl.config import compose_config
from covrl.learning.collectors import Workers, make_collector, make_train_env
from covrl.learning.policy import RolloutPolicy, make_actor

TARGET = 1.5  # 2 process workers' frames/s against one's (docs/cluster.md)


def frames_per_second(collector, batches: int) -> float:
    """Frames/s of ``batches`` batches of ``collector`` after its first."""
    it = iter(collector)
    next(it)
    tick, frames = time.perf_counter(), 0
    for _ in range(batches):
        frames += next(it).numel()
    seconds = time.perf_counter() - tick
    collector.shutdown()
    return frames / seconds


def measure(envs: int, workers: int, backend: str, batches: int) -> float:
    cfg = compose_config("config", [f"train.num_envs={envs}", f"train.collectors={workers}",
                                    f"train.collector_backend={backend}"])
    torch.manual_seed(0)
    env = make_train_env(cfg)
    actor = make_actor(env, cfg.model, "cpu")
    frames = envs * cfg.env.max_steps
    total = frames * (batches + 1)
    if workers == 0:
        return frames_per_second(make_collector(env, RolloutPolicy(actor, env.step_compiled),
                                                frames, total, "cpu"), batches)
    return frames_per_second(Workers(cfg, RolloutPolicy(actor), total, 0), batches)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--batches", type=int, default=3)
    parser.add_argument("--ray", action="store_true", help="also 2 Ray workers")
    args = parser.parse_args()
    print(f"B = {args.envs}, N = 4, 30x30, {args.batches} batches of 500 steps after one; "
          f"{torch.get_num_threads()} torch threads, {os.cpu_count()} cores; "
          f"load average {os.getloadavg()[0]:.2f}")
    b = args.envs
    paths = {"in process": (b, 0, "process"), "1 process worker": (b, 1, "process"),
             "2 process workers": (b, 2, "process"),
             "2 process workers, B each": (2 * b, 2, "process")}
    if args.ray:
        paths["2 ray workers"] = (b, 2, "ray")
    fps = {}
    for name, (envs, workers, backend) in paths.items():
        fps[name] = measure(envs, workers, backend, args.batches)
        print(f"{name:>26}: {fps[name]:8.0f} frames/s", flush=True)
    print()
    for name in ("2 process workers", "2 process workers, B each"):
        ratio = fps[name] / fps["1 process worker"]
        print(f"{name} / 1 worker: {ratio:.2f} (target >= {TARGET}: "
              f"{'PASS' if ratio >= TARGET else 'MISS'})")
    print(f"2 process workers / in process: "
          f"{fps['2 process workers'] / fps['in process']:.2f}")
    if args.ray:
        print(f"2 ray workers / 1 process worker: "
              f"{fps['2 ray workers'] / fps['1 process worker']:.2f}")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
