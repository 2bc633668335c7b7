"""How the env's step scales with the team: cost per agent-cell on the default path
(``CoverageEnv(num_envs=B, n_agents=N, grid_size=(W, W))``, ``compile="auto"``: compiled from
B = 64 on), random moves, from N = 4 on 30 x 30 (B = 1024) to swarms on large maps, against
the targets of ``docs/performance.md``; below N = 256 also with ``compile=False`` and
``compile=True``, the first block's seconds (its compilation) beside each. Each time is the
median of rounds after warm-up; the peak resident memory is the process's, after each case.
It prints; it asserts nothing.

    .venv/bin/python benchmarks/swarm_scaling.py            # N = 4, 16, 64 (and 256 with --large)
    .venv/bin/python benchmarks/swarm_scaling.py --default-only
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time

import torch

from covrl.envs import CoverageEnv

CASES = ((1024, 4, 30), (16, 16, 64), (4, 64, 128), (1, 64, 128))  # (B, N, W)
LARGE = ((1, 256, 256),)
RATIO_TARGET = 3.0  # N = 64 on 128 x 128 (B = 4) against N = 4 on 30 x 30 (B = 1024)
EPISODE_TARGET_S = 60.0  # a 64-agent 128 x 128 episode of 500 steps (B = 1)
MEMORY_TARGET_GB = 8.0  # N = 256 on 256 x 256, B = 1
PATHS = {"default": "auto", "eager": False, "compiled": True}  # CoverageEnv(compile=...)


def seconds_per_step(b: int, n: int, w: int, steps: int, rounds: int,
                     compile="auto") -> tuple[float, float]:
    """Median seconds a step over ``rounds`` blocks of ``steps`` steps, and the seconds of
    the first block (warm-up, and compilation where the step compiles)."""
    env = CoverageEnv(num_envs=b, n_agents=n, grid_size=(w, w), sensing_radius=5,
                      comm_range=5, seed=0, compile=compile)
    td = env.reset()
    g = torch.Generator().manual_seed(0)
    actions = [torch.randint(0, 5, (b, n), generator=g) for _ in range(8)]
    times = []
    for _ in range(rounds + 1):  # the first: warm-up (and compilation)
        start = time.perf_counter()
        for s in range(steps):
            td["agents", "action"] = actions[s % len(actions)]
            td = env.step(td)["next"]
        times.append(time.perf_counter() - start)
    return statistics.median(times[1:]) / steps, times[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--large", action="store_true", help="also N = 256 on 256 x 256")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--default-only", action="store_true",
                        help="time the default path only, not also compile=False and True")
    args = parser.parse_args()
    torch.set_num_threads(int(os.environ.get("THREADS", torch.get_num_threads())))
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, load average "
          f"{os.getloadavg()[0]:.2f}")
    print("default: compile='auto'; eager: compile=False; compiled: compile=True, with the "
          "first block's seconds (compilation) beside it")
    print(f"{'B':>5} {'N':>4} {'grid':>8} {'path':>9} {'ms / step':>10} "
          f"{'ns / agent-cell':>16} {'first block s':>14} {'peak RSS GB':>12}")
    # untimed: the first compile of the process, and inductor's pool of compile workers,
    # which starts after it and takes the cores for some seconds
    seconds_per_step(*CASES[0], steps=50, rounds=3)
    cost = {}
    for b, n, w in CASES + (LARGE if args.large else ()):
        steps = max(2, min(50, int(2e8 / (b * n * w * w))))  # blocks of 0.3 s or more
        paths = {"default": "auto"} if (b, n, w) in LARGE or args.default_only else PATHS
        for path, compile in paths.items():
            t, first = seconds_per_step(b, n, w, steps, args.rounds, compile)
            cost[b, n, w, path] = t / (b * n * w * w)
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
            print(f"{b:>5} {n:>4} {f'{w}x{w}':>8} {path:>9} {t * 1e3:>10.1f} "
                  f"{t / (b * n * w * w) * 1e9:>16.2f} {first:>14.1f} {rss:>12.2f}", flush=True)
    # at B = 1024 the default path is compile=True's: the ratio against either timing of it
    ratios = {p: cost[4, 64, 128, "default"] / cost[1024, 4, 30, p]
              for p in ("default", "compiled") if (1024, 4, 30, p) in cost}
    episode = 500 * cost[1, 64, 128, "default"] * 64 * 128 * 128
    print(f"per agent-cell, N = 64 (B = 4) / N = 4 (B = 1024): "
          f"{', '.join(f'{r:.1f}x against its {p} timing' for p, r in ratios.items())}, "
          f"target <= {RATIO_TARGET:g}x: "
          f"{'PASS' if max(ratios.values()) <= RATIO_TARGET else 'MISS'}")
    print(f"a 64-agent 128x128 episode of 500 steps (B = 1): {episode:.0f} s, target <= "
          f"{EPISODE_TARGET_S:g} s: {'PASS' if episode <= EPISODE_TARGET_S else 'MISS'}")
    if args.large:
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
        print(f"N = 256 on 256x256 (B = 1) stepped; peak RSS {rss:.1f} GB, target <= "
              f"{MEMORY_TARGET_GB:g} GB: {'PASS' if rss <= MEMORY_TARGET_GB else 'MISS'}")


if __name__ == "__main__":
    main()
