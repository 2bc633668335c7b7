"""The centralised rollout teacher's cost per labelled state as the team and the grid grow:
what labelling a configuration for DAgger costs (``covrl.learning.imitation``).

For each configuration it builds the env DAgger labels in (``--envs`` envs, the student's
recipe's env: ``student_soft_v1``), lets the teacher drive ``--steps`` steps from the start
states after ``--warmup`` untimed steps (which compile its continuations: the first move's
batch and the continuations' sizes, eighths of it, each once), and prints the seconds per
labelled state (one env's state at one step) and what one round of ``--envs`` episodes of 500
steps would take at that rate, and the 3 rounds ``student_universal_v1`` labels a
configuration. The teacher's rate moves along an episode (its continuations stop at the
episode's end, and a spread-out team's bases cost otherwise), so this is the start's rate.
Asserts nothing.

    .venv/bin/python benchmarks/teacher_cost.py [--envs 16] [--steps 10] [--warmup 10]
        [--comm-range 5] [--configs N:W ...]   (default 4:30 6:30 8:30 8:60 16:60)
"""

from __future__ import annotations

import argparse
import os
import time

import torch

from covrl.config import compose_config
from covrl.learning.collectors import make_train_env
from covrl.learning.imitation import make_teacher
from covrl.learning.policy import ACTION
from covrl.runs import start


def seconds_per_state(n_agents: int, width: int, envs: int, steps: int, warmup: int,
                      comm_range: float) -> float:
    cfg = compose_config("config", ["recipe=student_soft_v1", f"env.n_agents={n_agents}",
                                    f"env.grid_size=[{width},{width}]",
                                    "env.sensing_radius=5", f"env.comm_range={comm_range}",
                                    f"train.num_envs={envs}"])
    start(cfg)
    env = make_train_env(cfg, maps=("z", "awareness"))
    teacher = make_teacher(env, cfg.train)
    td = env.reset()
    elapsed = 0.0
    for t in range(warmup + steps):
        tick = time.perf_counter()
        move = teacher(td.clone()).get(ACTION)
        if t >= warmup:
            elapsed += time.perf_counter() - tick
        td = env.step_mdp(env.step(td.set(ACTION, move)))
    return elapsed / (steps * envs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=10)
    parser.add_argument("--comm-range", type=float, default=5.0)
    parser.add_argument("--configs", nargs="+", default=["4:30", "6:30", "8:30", "8:60",
                                                         "16:60"])
    args = parser.parse_args()
    print(f"load average at the start: {os.getloadavg()}; torch threads "
          f"{torch.get_num_threads()}; {args.envs} envs, {args.steps} timed steps after "
          f"{args.warmup}, sigma 5, R {args.comm_range:g}")
    print(f"{'N':>3} {'grid':>7} {'s / state':>10} {'round (min)':>12} {'3 rounds (h)':>13}")
    for config in args.configs:
        n, w = (int(v) for v in config.split(":"))
        rate = seconds_per_state(n, w, args.envs, args.steps, args.warmup, args.comm_range)
        round_s = rate * args.envs * 500
        print(f"{n:>3} {f'{w}x{w}':>7} {rate:>10.3f} {round_s / 60:>12.1f} "
              f"{3 * round_s / 3600:>13.2f}", flush=True)
    print(f"load average at the end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
