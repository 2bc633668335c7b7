"""Throughput of the coverage env, and how it compares with a plain loop and a memory floor.

For each grid, number of agents N and batch size B it times, per step of all B envs:

- ``pure eager`` / ``pure compiled``: :func:`covrl.envs.step.step`, as is and through
  :func:`~covrl.envs.step.compiled_step` (compilation timed separately);
- ``env default`` / ``env eager`` / ``env compiled``: ``CoverageEnv.step`` through TorchRL,
  with the default ``compile="auto"`` / ``compile=False`` / ``compile=True``;
- ``collector``: the training's collector in one process
  (:func:`covrl.learning.collectors.make_collector`) with a random policy on the compiled env,
  keeping what training keeps (the maps the paper's actor does not read, ``z`` and
  ``awareness``, not written, as in :func:`covrl.learning.collectors.make_train_env`);
- ``reference``: :class:`covrl.envs.reference.ReferenceCoverage`, Python loops over envs and
  agents. Its cost is linear in B, so it is timed at B <= 4 and extrapolated to B;
- ``floor``: one ``torch`` copy of as many bytes as a step must at least read and write (the
  awareness state in, the observation out): ``dst.copy_(src)`` with ``src`` and ``dst`` each
  of ``awareness.nbytes + observation.nbytes`` bytes.

Every time is the median over rounds that time one block of calls of every path in turn,
after warm-up, so that a slow spell of the (shared) machine falls on all paths alike. It
prints tables, ratios and the targets of ``docs/performance.md`` as PASS / MISS; it asserts
nothing. The effect of the malloc tuning of :mod:`covrl.envs.malloc` is measured in a child
process with it turned off.

    .venv/bin/python benchmarks/env_throughput.py           # the full grid
    .venv/bin/python benchmarks/env_throughput.py --quick   # 30x30, N = 4, B in {1, 64, 1024}
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
import warnings

import torch
from tensordict.nn import TensorDictModule
from torch import nn

from covrl.envs import CoverageEnv
from covrl.envs import step as step_module
from covrl.envs.malloc import keep_freed_memory
from covrl.envs.reference import ReferenceCoverage
from covrl.learning.collectors import make_collector

PATHS = ("pure eager", "pure compiled", "env default", "env eager", "env compiled", "collector",
         "reference")
TARGET = dict(grid=30, n_agents=4, batch=1024)  # the targets' configuration
REFERENCE_BATCH = 4  # the reference loop's cost per env-step does not depend on B
COLLECTOR_STEPS = 16  # steps per collector batch, fewer where that batch would pass:
COLLECTOR_BYTES = 2**29  # the most memory one collector batch may take
N_ACTIONS = 16  # distinct random action sets, cycled


def interleaved(calls: dict, min_time: float, repeats: int) -> dict[str, float]:
    """Median seconds per unit of each ``name -> (fn, units per call)``, over ``repeats``
    rounds that time one block (of at least ``min_time``) of every ``fn`` in turn, so that a
    slow spell of this shared machine falls on every path of the round alike."""
    sizes = {}
    for name, (fn, _) in calls.items():
        fn()  # warm-up
        start = time.perf_counter()
        fn()
        sizes[name] = max(1, math.ceil(min_time / max(time.perf_counter() - start, 1e-9)))
    blocks = {name: [] for name in calls}
    for _ in range(repeats):
        for name, (fn, units) in calls.items():
            start = time.perf_counter()
            for _ in range(sizes[name]):
                fn()
            blocks[name].append((time.perf_counter() - start) / (sizes[name] * units))
    return {name: statistics.median(b) for name, b in blocks.items()}


class PureStep:
    """Calls ``step_fn`` on a state it carries forward, with pre-drawn random actions."""

    def __init__(self, step_fn, env: CoverageEnv, actions: torch.Tensor):
        self.step_fn, self.params, self.state = step_fn, env.params, env.state
        self.actions = itertools.cycle(actions)

    def __call__(self):
        self.state, _ = self.step_fn(self.state, next(self.actions), self.params)


class EnvStep:
    """``env.step`` on one tensordict whose action is replaced before each call. Its
    ``"next"`` is dropped first, as ``step_mdp`` drops it in a rollout or a collector: a
    ``"next"`` already there is merged into the new one, ~75 us of key walking at B = 64."""

    def __init__(self, env: CoverageEnv, actions: torch.Tensor):
        self.env, self.td, self.actions = env, env.reset(), itertools.cycle(actions)

    def __call__(self):
        self.td.pop("next", None)
        self.td.set(("agents", "action"), next(self.actions))
        self.env.step(self.td)


class RandomMoves(nn.Module):
    """A random policy at the cost of one ``randint`` (TorchRL's spec sampling, the default
    policy of a collector, costs ~0.3 ms a step in tensordict bookkeeping)."""

    def forward(self, position: torch.Tensor) -> torch.Tensor:
        return torch.randint(0, 5, position.shape[:-1], device=position.device)


def collector_batches(env: CoverageEnv, batch: int):
    """``(next batch, steps per batch)`` of the training's collector on ``env`` (which writes
    the maps training keeps), with a random policy."""
    w, h = env.params.grid_size
    # the observation, in the step's input and its "next", per step of B envs
    bytes_per_step = 4 * batch * env.n_agents * (h * w + 2) * 2
    steps = max(1, min(COLLECTOR_STEPS, COLLECTOR_BYTES // bytes_per_step))
    policy = TensorDictModule(RandomMoves(), in_keys=[("agents", "position")],
                              out_keys=[("agents", "action")])
    with warnings.catch_warnings():  # TorchRL warns that a policy without parameters
        warnings.filterwarnings("ignore", "A policy device was provided")  # has none to place
        collector = make_collector(env, policy, batch * steps, -1, env.device)
    batches = iter(collector)
    next(batches)  # the first batch includes the reset and the buffers' allocation
    return (lambda: next(batches)), steps, collector


def reference_call(env: CoverageEnv, actions: torch.Tensor, batch: int):
    """``(one step of REFERENCE_BATCH envs, the fraction of B that is)``: the reference loop's
    cost is linear in B, so it is timed on a few envs and extrapolated."""
    b = min(batch, REFERENCE_BATCH)
    ref = ReferenceCoverage(env.params, env.state.position[:b].numpy())
    action = itertools.cycle(actions[:, :b].numpy())
    return (lambda: ref.step(next(action))), b / batch


def floor_call(env: CoverageEnv):
    """One copy of the bytes a step must read (awareness) and write (observation)."""
    w, h = env.params.grid_size
    b, n = env.batch_size[0], env.n_agents
    floats = b * n * h * w + b * n * (2 + h * w)
    src, dst = torch.rand(floats), torch.empty(floats)
    return lambda: dst.copy_(src)


def measure(grid: int, n_agents: int, batch: int, paths, min_time: float,
            repeats: int) -> dict:
    """Seconds per step of every path in ``paths`` for one configuration, and the floor."""
    torch._dynamo.reset()  # one graph per shape; without this dynamo stops compiling at 8
    config = dict(num_envs=batch, n_agents=n_agents, grid_size=(grid, grid), seed=0)
    g = torch.Generator().manual_seed(0)
    actions = torch.randint(0, 5, (N_ACTIONS, batch, n_agents), generator=g)
    eager, compiled = CoverageEnv(**config, compile=False), CoverageEnv(**config, compile=True)
    eager.reset()
    out, calls, collector = {}, {"floor": (floor_call(eager), 1)}, None
    if "pure eager" in paths:
        calls["pure eager"] = (PureStep(step_module.step, eager, actions), 1)
    if paths & {"pure compiled", "env compiled", "collector"}:
        first = PureStep(step_module.compiled_step(), eager, actions)
        start = time.perf_counter()
        first()
        out["compile s"] = time.perf_counter() - start
        if "pure compiled" in paths:
            calls["pure compiled"] = (first, 1)
    if "env default" in paths:
        calls["env default"] = (EnvStep(CoverageEnv(**config), actions), 1)
    if "env eager" in paths:
        calls["env eager"] = (EnvStep(eager, actions), 1)
    if "env compiled" in paths:
        calls["env compiled"] = (EnvStep(compiled, actions), 1)
    if "collector" in paths:
        kept = CoverageEnv(**config, compile=True, maps=("observation",))
        fn, steps, collector = collector_batches(kept, batch)
        calls["collector"] = (fn, steps)
    if "reference" in paths:
        calls["reference"] = reference_call(eager, actions, batch)
    out.update(interleaved(calls, min_time, repeats))
    if collector is not None:
        collector.shutdown()
    return out


def untuned_malloc(grid: int, n_agents: int, batch: int, args) -> dict:
    """The pure steps of one configuration in a child process with glibc's default malloc."""
    cmd = [sys.executable, __file__, "--grid", str(grid), "--agents", str(n_agents),
           "--batch", str(batch), "--paths", "pure eager", "pure compiled",
           "--min-time", str(args.min_time), "--repeats", str(args.repeats), "--json"]
    env = dict(os.environ, COVRL_NO_MALLOC_TUNING="1")
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.splitlines()[-1])["results"][0]


def cells(values, spec: str) -> str:
    """Format optional numbers with a format ``spec`` like '>8.1f'; a missing one prints '-'."""
    width = int("".join(c for c in spec.split(".")[0] if c.isdigit()))
    return " ".join(f"{v:{spec}}" if v is not None else f"{'-':>{width}}" for v in values)


def report(rows: list[dict], malloc: dict | None) -> None:
    print("\nPer step of all B envs; env-steps/s = B / time, agent-steps/s = B N / time.")
    print("'reference' is timed at B <= 4 and extrapolated linearly to B.\n")
    print(f"{'grid':>5} {'N':>2} {'B':>5}  {'path':<14} {'ms/step':>10} {'env-steps/s':>12} "
          f"{'agent-steps/s':>13}")
    for row in rows:
        g, n, b = row["grid"], row["n_agents"], row["batch"]
        for path in PATHS:
            if path in row:
                t = row[path]
                print(f"{g:>2}x{g:<2} {n:>2} {b:>5}  {path:<14} {t * 1e3:10.3f} {b / t:12.4g} "
                      f"{b * n / t:13.4g}")
    print("\nRatios, measured in the same run (pure step eager / compiled):")
    print("  x floor = step / one copy of awareness + observation bytes (lower is better)")
    print("  x reference = reference loop / step (higher is better)")
    print("  env overhead = env.step / pure step - 1\n")
    print(f"{'grid':>5} {'N':>2} {'B':>5} {'floor ms':>9} {'compile s':>9}   "
          f"{'x floor':^17} {'x reference':^17} {'env overhead':^17}")
    for row in rows:
        pure = [row.get("pure eager"), row.get("pure compiled")]
        floor = [t / row["floor"] if t else None for t in pure]
        ref = [row["reference"] / t if t and "reference" in row else None for t in pure]
        env = [row[e] / t - 1 if t and e in row else None
               for e, t in zip(("env eager", "env compiled"), pure, strict=True)]
        g = row["grid"]
        print(f"{g:>2}x{g:<2} {row['n_agents']:>2} {row['batch']:>5} {row['floor'] * 1e3:9.3f} "
              f"{cells([row.get('compile s')], '>9.1f')}   {cells(floor, '>8.1f')} "
              f"{cells(ref, '>8.0f')} {cells(env, '>+8.0%')}")
    if malloc is not None:
        tuned, untuned = malloc["tuned"], malloc["untuned"]
        print(f"\nglibc malloc tuning, {malloc['config']}: default malloc / tuned")
        for path in ("pure eager", "pure compiled"):
            print(f"  {path:<14} {untuned[path] * 1e3:9.3f} ms / {tuned[path] * 1e3:9.3f} ms"
                  f" = {untuned[path] / tuned[path]:.2f}x")
    targets(rows)


def targets(rows: list[dict]) -> None:
    """PASS / MISS for the targets, on the rows of :data:`TARGET`'s grid and N."""
    at = {r["batch"]: r for r in rows
          if r["grid"] == TARGET["grid"] and r["n_agents"] == TARGET["n_agents"]}
    checks = []
    big = at.get(TARGET["batch"], {})
    if "reference" in big and "env default" in big:
        checks.append(("B=1024: default-constructed env.step >= 40x the reference loop",
                       big["reference"] / big["env default"], ">=", 40))
    pure = [big[k] for k in ("pure eager", "pure compiled") if k in big]
    if "reference" in big and pure:
        checks.append(("B=1024: fastest step >= 120x the reference loop",
                       big["reference"] / min(pure), ">=", 120))
        checks.append(("B=1024: fastest step <= 3x the memory floor (ambition)",
                       min(pure) / big["floor"], "<=", 3))
    for b, row in sorted(at.items()):
        if b >= 64 and {"collector", "env compiled"} <= row.keys():
            checks.append((f"B={b}: collector <= 1.5x the bare env.step (compiled)",
                           row["collector"] / row["env compiled"], "<=", 1.5))
    if {"env compiled", "pure compiled"} <= at.get(64, {}).keys():
        checks.append(("B=64: env.step <= 1.5x the pure step (compiled)",
                       at[64]["env compiled"] / at[64]["pure compiled"], "<=", 1.5))
    if not checks:
        return
    print(f"\nTargets at {TARGET['grid']}x{TARGET['grid']}, N = {TARGET['n_agents']}:")
    for name, value, sense, bound in checks:
        ok = value <= bound if sense == "<=" else value >= bound
        print(f"  {'PASS' if ok else 'MISS'}  {name}: {value:.2f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="only 30x30, N = 4, B in {1, 64, 1024}")
    parser.add_argument("--grid", type=int, nargs="+", default=[30, 64],
                        help="square grid sides (default: 30 64)")
    parser.add_argument("--agents", type=int, nargs="+", default=[2, 4, 6])
    parser.add_argument("--batch", type=int, nargs="+", default=[1, 64, 1024])
    parser.add_argument("--paths", nargs="+", choices=PATHS, default=list(PATHS))
    parser.add_argument("--min-time", type=float, default=0.2,
                        help="seconds per timed block (default 0.2)")
    parser.add_argument("--repeats", type=int, default=5, help="timed blocks (default 5)")
    parser.add_argument("--no-malloc", action="store_true",
                        help="skip the child process without malloc tuning")
    parser.add_argument("--json", action="store_true", help="print results as one JSON line")
    args = parser.parse_args()
    if args.quick:
        args.grid, args.agents, args.batch = [30], [4], [1, 64, 1024]
    for name in ("grid", "agents", "batch"):
        if min(getattr(args, name)) < (2 if name == "grid" else 1):
            parser.error(f"--{name} {getattr(args, name)}: must be >= 2 for grid, >= 1 otherwise")

    tuned = keep_freed_memory()
    if not args.json:
        print(f"torch {torch.__version__}, {torch.get_num_threads()} threads on {os.cpu_count()} "
              f"CPUs ({platform.machine()}), malloc tuned: {tuned}, "
              f"load average {os.getloadavg()[0]:.2f}")
    rows = []
    for grid in args.grid:
        for n_agents in args.agents:
            for batch in args.batch:
                row = dict(grid=grid, n_agents=n_agents, batch=batch)
                row.update(measure(grid, n_agents, batch, set(args.paths), args.min_time,
                                   args.repeats))
                rows.append(row)
                if not args.json:
                    print(f"  measured {grid}x{grid} N={n_agents} B={batch}", flush=True)
    if args.json:
        print(json.dumps({"malloc_tuned": tuned, "results": rows}))
        return
    malloc = None
    pure = {"pure eager", "pure compiled"}
    if not args.no_malloc and tuned and pure <= set(args.paths):
        biggest = max(rows, key=lambda r: r["batch"] * r["n_agents"] * r["grid"] ** 2)
        key = (biggest["grid"], biggest["n_agents"], biggest["batch"])
        malloc = dict(config="{}x{}, N = {}, B = {}".format(key[0], *key),
                      tuned=biggest, untuned=untuned_malloc(*key, args))
    report(rows, malloc)
    print(f"\nload average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
