"""``covrl-report DIR [DIR ...] --out OUTDIR``: section IV's table and figures from result files.

Every ``results.json`` under the given folders is one run: a training (``method`` ippo or
mappo, with ``tb/`` or ``logs/`` scalars, ``eval_maps.npz`` and ``rollout.gif`` beside it) or a
baseline evaluation (``method`` random, lawnmower, greedy, ...). Runs are grouped by
configuration (N, sigma, R) and method; writes into ``OUTDIR`` (default ``./report``):

- ``table1.md``: Table I side by side with the paper's values (``covrl/data/paper_table1.csv``)
  -- min / max / mean awareness and xi -- and a second table of metrics beyond the paper
  (fraction of steps connected, fraction of cells with Z > 0.9 at the end, mean revisit
  interval, collisions). The best value per column within a configuration is bold: highest
  awareness, xi, connected fraction and cells above 0.9; lowest revisit interval and
  collisions. Ties at the printed precision are all bold.
- ``fig4_reward.png``: mean episode reward per agent during training (N = 4).
- ``fig5_awareness_maps.png``: Z after the first and the last step, the paper's three
  configurations.
- ``fig6_awareness_over_time.png``: mean Z over time, mean +- 1 std over episodes, N = 2, 4, 6.
- ``rollout_strip.png``: frames of one evaluation rollout of the better learned team at the
  paper preset (N = 4, sigma = 5, R = 15), or at the first configuration that has one.
- ``aggregate.md`` and ``aggregate.png`` (:mod:`covrl.aggregate`), where two configurations
  or more have learned runs and baselines: normalised scores over all configurations at once
  (interquartile mean, performance profiles, probability of improvement; rliable).
- ``transfer.md``, where there are ``covrl-evaluate env.n_agents=M`` results: policies
  trained on N agents run on M, beside the baselines at each M.
- ``robustness.md``, where there are results of evaluations in which agents fail
  (``eval.failures=k``): each method with 0, 1, 2 ... failing agents; and
  ``robustness.png``, awareness over time per number failing, where the curves were kept.
- ``gifs/``, only with ``--gifs``: one rollout of a trained team per configuration. GIFs are
  large, so they are not written by default, and ``docs/results/gifs/`` is ignored by git.
A figure whose inputs are missing is skipped with a printed note.

Confidence intervals: a covrl cell is ``mean +- h``, the two-sided 95% t-interval,
``h = t(0.975, n - 1) s / sqrt(n)`` with ``s`` the sample standard deviation of n values. For a
learned method with two training seeds or more the values are the seeds' means over their
evaluation episodes (the seed is the unit of replication: episodes of one trained policy are
not independent replications of the training); for one seed, and for a baseline (deterministic
given the evaluation seed), they are the evaluation episodes, and the cell is marked ``ᵉ``.
The spread over evaluation episodes is shown apart, in its own table. SciPy is not a
dependency, so ``t`` comes from a table for df <= 30 (exact to 1e-6) and, beyond, from the
Cornish-Fisher expansion of the t quantile around the normal one (Abramowitz & Stegun 26.7.5;
error < 1e-8 for df > 30). With n = 1 there is no interval (``n/a``).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
import statistics
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta
from importlib import resources
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from covrl.atomic import write_atomic

# A learned method is the algorithm, with "+<recipe>" for recipes other than the paper's:
# recipe=paper, recipe=shared (the project's first set-up), recipe=covrl_wide and recipe=covrl_local
# (recipe=covrl with 256-256 and with 64-64, as it was for the Table I runs labelled so) and
# recipe=covrl (the project's best).
RECIPES = ("", "+shared", "+covrl_wide", "+covrl_local", "+covrl")
ALGORITHMS = ("ippo", "mappo")  # as covrl.config.ALGOS, not imported from there: it loads torch
LEARNED = tuple(f"{algo}{recipe}" for recipe in RECIPES for algo in ALGORITHMS)
BASELINES = ("random", "lawnmower", "greedy", "formation", "formation_local",
             "formation_tree")  # display order
PAPER = "paper (PPO)"
PRESET = (4, 5.0, 15.0)  # the paper preset: covrl-train with no overrides
FIG4_CONFIG = PRESET
FIG5_CONFIGS = ((4, 5.0, 15.0), (4, 7.0, 15.0), (6, 5.0, 15.0))
FIG6_CONFIGS = ((2, 5.0, 15.0), (4, 5.0, 15.0), (6, 5.0, 15.0))
STEP_SECONDS = 0.1  # section IV: each step lasts 0.1 s
AWARENESS_CMAP = "Blues"  # as covrl.envs.render, not imported from there: it loads torchrl
COLOURS = {"ippo": "tab:blue", "mappo": "tab:orange", "ippo+shared": "tab:olive",
           "mappo+shared": "tab:purple", "ippo+covrl": "tab:green", "mappo+covrl": "tab:red",
           "ippo+covrl_wide": "tab:cyan", "mappo+covrl_wide": "tab:pink",
           "ippo+covrl_local": "tab:brown", "mappo+covrl_local": "gold"}
BASELINE_COLOUR = "tab:gray"


@dataclass(frozen=True)
class Column:
    key: str  # in results.json["per_episode"] and the paper's data file
    title: str
    digits: int
    higher_is_better: bool = True


TABLE1 = (Column("min_awareness", "min Z(k_end)", 4), Column("max_awareness", "max Z(k_end)", 4),
          Column("mean_awareness", "mean Z", 4), Column("connectivity_score", "ξ (0–100)", 3))
EXTRAS = (Column("connected_fraction", "steps connected (fraction)", 4),
          Column("cells_above_0.9", "cells with Z > 0.9 at end (fraction)", 4),
          Column("revisit_interval", "revisit interval (steps)", 2, higher_is_better=False),
          Column("collisions", "collisions per episode", 2, higher_is_better=False))

Config = tuple[int, float, float]  # (N, sigma in m, R in m)


def config_of(env: dict, source: Path) -> Config:
    """A run's ``(N, sigma, R)``; the tables group runs by one sigma per team."""
    sigma = env["sensing_radius"]
    if isinstance(sigma, list):
        raise SystemExit(f"covrl-report: {source} has one sensing radius per agent "
                         f"({sigma}); the report's tables group runs by a single sigma")
    return int(env["n_agents"]), float(sigma), float(env["comm_range"])


@dataclass(frozen=True)
class Run:
    """One results.json and the folder it lies in."""

    path: Path
    method: str
    config: Config
    result: dict

    @property
    def seed(self):
        return self.result.get("config", {}).get("train", {}).get("seed")

    @property
    def max_steps(self) -> int:
        return int(self.result["config"]["env"]["max_steps"])


# --- reading ---------------------------------------------------------------------------------

def read_runs(dirs: Iterable[Path], name: str, keep=lambda result: True) -> list[Run]:
    """A :class:`Run` of every file ``name`` under ``dirs`` (recursively) whose contents
    ``keep`` accepts, each folder once."""
    seen, runs = set(), []
    for root in dirs:
        root = Path(root)
        if not root.is_dir():
            raise SystemExit(f"covrl-report: {str(root)!r} is not a folder")
        for file in sorted(root.rglob(name)):
            folder = file.parent.resolve()
            if folder in seen:
                continue
            seen.add(folder)
            result = json.loads(file.read_text())
            if not keep(result):
                continue
            runs.append(Run(folder, run_method(result), config_of(result["config"]["env"], file),
                            result))
    return runs


def failures_of(result: dict) -> int:
    """How many agents fail in each episode of the evaluation a result is of (0 for results
    older than the option): ``covrl-evaluate`` records its ``eval`` beside the training's
    config, the other entry points inside it."""
    eval_cfg = result.get("eval") or result.get("config", {}).get("eval", {})
    return int(eval_cfg.get("failures") or 0)


def find_runs(dirs: Iterable[Path]) -> list[Run]:
    """Every ``results.json`` under ``dirs`` of an evaluation without failures: trainings
    and baseline evaluations (those with failures are :func:`find_failures`')."""
    return read_runs(dirs, "results.json", keep=lambda result: failures_of(result) == 0)


def find_failures(dirs: Iterable[Path]) -> list[Run]:
    """Results (``results.json`` of baselines, ``evaluation.json`` of saved policies) of
    evaluations in which agents fail, at the number of agents they were trained with."""
    def keep(result):
        return failures_of(result) > 0 and "n_agents" not in result.get("env_overrides", {})

    return [*read_runs(dirs, "results.json", keep), *read_runs(dirs, "evaluation.json", keep)]


def run_method(result: dict) -> str:
    """``ippo``, ``mappo+covrl``, ``greedy``...: the algorithm (or baseline) and the recipe."""
    method = result.get("method") or result["config"]["algo"]["name"]
    recipe = result.get("recipe", "paper")
    return method if recipe == "paper" else f"{method}+{recipe}"


def find_transfers(dirs: Iterable[Path]) -> list[Run]:
    """``covrl-evaluate`` results (``evaluation.json``) of a policy run with another number of
    agents than it was trained with; ``Run.config`` is the evaluated one."""
    return read_runs(dirs, "evaluation.json", keep=lambda result: failures_of(result) == 0
                     and "n_agents" in result.get("env_overrides", {}))


def group_runs(runs: Iterable[Run]) -> dict[Config, dict[str, list[Run]]]:
    groups: dict[Config, dict[str, list[Run]]] = defaultdict(lambda: defaultdict(list))
    for run in runs:
        groups[run.config][run.method].append(run)
    return groups


def method_order(methods: Iterable[str]) -> list[str]:
    known = [*LEARNED, *BASELINES]
    return sorted(methods, key=lambda m: (known.index(m), "") if m in known else (len(known), m))


def load_paper_table(path: Path | None = None) -> dict[Config, dict[str, str]]:
    """The paper's Table I: config -> column key -> the value as printed."""
    source = resources.files("covrl") / "data" / "paper_table1.csv" if path is None else path
    with source.open(encoding="utf-8") as handle:
        rows = csv.DictReader(line for line in handle if not line.startswith("#"))
        return {(int(r["n_agents"]), float(r["sensing_radius"]), float(r["comm_range"])):
                {c.key: r[c.key] for c in TABLE1} for r in rows}


def read_reward_curve(run: Run, tag: str = "episode_reward/mean") -> tuple[np.ndarray, np.ndarray]:
    """``(frames, value)`` of a logged training scalar, from TensorBoard events, the CSV
    logger's files, or the one ``scalars.csv`` of a run committed in compact form
    (``experiments/export_runs.py``); empty arrays if the run logged none of them."""
    events = sorted((run.path / "tb").rglob("events.out.tfevents.*"))
    points: dict[int, float] = {}
    if (run.path / "scalars.csv").exists():
        with open(run.path / "scalars.csv", newline="") as f:
            points = {int(float(row["frames"])): float(row[tag])
                      for row in csv.DictReader(f) if row.get(tag)}
    elif events:
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

        for file in events:  # a resumed run appends a new events file; later steps win
            acc = EventAccumulator(str(file), size_guidance={"scalars": 0})
            acc.Reload()
            if tag in acc.Tags()["scalars"]:
                points.update((e.step, e.value) for e in acc.Scalars(tag))
    else:
        for file in sorted((run.path / "logs").rglob(f"scalars/{tag}.csv")):
            for line in file.read_text().splitlines():
                if line.strip():
                    step, value = line.split(",")[:2]
                    points[int(float(step))] = float(value)
    steps = np.array(sorted(points), dtype=float)
    return steps, np.array([points[int(s)] for s in steps], dtype=float)


# --- statistics ------------------------------------------------------------------------------

T_975 = (12.706205, 4.302653, 3.182446, 2.776445, 2.570582, 2.446912, 2.364624, 2.306004,
         2.262157, 2.228139, 2.200985, 2.178813, 2.160369, 2.144787, 2.131450, 2.119905,
         2.109816, 2.100922, 2.093024, 2.085963, 2.079614, 2.073873, 2.068658, 2.063899,
         2.059539, 2.055529, 2.051831, 2.048407, 2.045230, 2.042272)  # t(0.975, df), df = 1..30


def t_quantile_975(df: int) -> float:
    """The 0.975 quantile of Student's t with ``df`` degrees of freedom."""
    if df < 1:
        raise ValueError(f"df={df} is not allowed: df must be >= 1")
    if df <= len(T_975):
        return T_975[df - 1]
    z = statistics.NormalDist().inv_cdf(0.975)
    return (z + (z**3 + z) / (4 * df) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2)
            + (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * df**3)
            + (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / (92160 * df**4))


def mean_ci(values: Sequence[float]) -> tuple[float, float]:
    """``(mean, half-width of the 95% t-interval)``; the half-width is nan for n < 2."""
    n = len(values)
    mean = statistics.fmean(values)
    if n < 2:
        return mean, math.nan
    return mean, t_quantile_975(n - 1) * statistics.stdev(values) / math.sqrt(n)


def pooled(runs: Iterable[Run], key: str) -> list[float]:
    """The per-episode values of ``key`` over every run (seed), concatenated."""
    return [float(v) for run in runs for v in run.result["per_episode"].get(key, [])]


def pooled_mean(runs: Sequence[Run], key: str = "mean_awareness") -> float:
    values = pooled(runs, key)
    return statistics.fmean(values) if values else -math.inf


def is_trained(method: str) -> bool:
    """Whether ``method`` is a trained team (``ippo``, ``mappo+<any recipe>``), not a
    controller or the paper's printed row."""
    return method.partition("+")[0] in ALGORITHMS


def best_baseline(methods: dict[str, list[Run]], exclude: Sequence[str] = ()) -> str | None:
    """The non-learned controller (less ``exclude``) with the highest mean awareness among
    ``methods``; a trained team of any recipe is never one."""
    names = [m for m in methods if not is_trained(m) and m != PAPER and m not in exclude]
    return max(method_order(names), key=lambda m: pooled_mean(methods[m]), default=None)


# --- table1.md -------------------------------------------------------------------------------

def fmt_num(value: float, digits: int) -> str:
    return f"{value:.{digits}f}"


def fmt_config(config: Config) -> str:
    n, sigma, comm = config
    return f"N = {n}, σ = {sigma:g} m, R = {comm:g} m"


def method_label(method: str) -> str:
    if method == PAPER:
        return PAPER
    if not is_trained(method):
        return f"{method} (baseline)"
    algo, _, recipe = method.partition("+")
    return f"covrl {algo.upper()}" + (f", recipe={recipe}" if recipe else "")


def sample_size(runs: Sequence[Run]) -> str:
    episodes = {len(r.result["per_episode"]["mean_awareness"]) for r in runs}
    if len(episodes) == 1:
        return f"{len(runs)} × {episodes.pop()}"
    return f"{len(runs)} runs, n = {len(pooled(runs, 'mean_awareness'))}"


def seed_values(runs: Sequence[Run], key: str) -> tuple[list[float], bool]:
    """The values a cell's interval is over, and whether they are seeds: each run's mean
    over its episodes where there are two runs or more, else the episodes."""
    if len(runs) >= 2:
        means = [statistics.fmean(pooled([r], key)) for r in runs if pooled([r], key)]
        return means, True
    return pooled(runs, key), False


def episode_sd(runs: Sequence[Run], key: str) -> float:
    """The standard deviation over one run's evaluation episodes, averaged over the runs."""
    sds = [statistics.stdev(v) for v in (pooled([r], key) for r in runs) if len(v) >= 2]
    return statistics.fmean(sds) if sds else math.nan


def table_block(config: Config, methods: dict[str, list[Run]], columns: Sequence[Column],
                paper: dict[str, str] | None) -> list[str]:
    """Markdown rows of one configuration: the paper's row (if given), then one per method."""
    cells: list[tuple[str, str, list[tuple[float, str]]]] = []  # label, n, [(value, text)]
    if paper is not None:
        cells.append((PAPER, "10 episodes",
                      [(round(float(paper[c.key]), c.digits), paper[c.key]) for c in columns]))
    for method in method_order(methods):
        runs = methods[method]
        row = []
        for col in columns:
            values, over_seeds = seed_values(runs, col.key)
            if not values:
                row.append((math.nan, "—"))
                continue
            mean, half = mean_ci(values)
            text = fmt_num(mean, col.digits) + " ± " + (
                "n/a" if math.isnan(half) else fmt_num(half, col.digits)) + (
                "" if over_seeds else "ᵉ")
            row.append((round(mean, col.digits), text))
        cells.append((method_label(method), sample_size(runs), row))
    for j, col in enumerate(columns):
        if len(cells) < 2:  # nothing to compare against
            break
        values = [row[j][0] for _, _, row in cells if not math.isnan(row[j][0])]
        if not values:
            continue
        best = max(values) if col.higher_is_better else min(values)
        for _, _, row in cells:
            if row[j][0] == best:
                row[j] = (row[j][0], f"**{row[j][1]}**")
    n, sigma, comm = config
    return [f"| {n} | {sigma:g} | {comm:g} | {label} | {size} | "
            + " | ".join(text for _, text in row) + " |" for label, size, row in cells]


def table_header(columns: Sequence[Column]) -> list[str]:
    titles = ["N", "σ (m)", "R (m)", "method", "seeds × episodes", *(c.title for c in columns)]
    return ["| " + " | ".join(titles) + " |", "|" + "---|" * len(titles)]


def sweep_time(runs: Sequence[Run]) -> str:
    """The runs' total run time, the span from the first start to the last finish where the
    runs record when they finished, and the machines they name."""
    seconds = [r.result["wall_seconds"] for r in runs if "wall_seconds" in r.result]
    if not seconds:
        return ""
    text = f"Run time: {sum(seconds) / 3600:.1f} h summed over the runs"
    timed = [(datetime.fromisoformat(r.result["finished_at"]), r.result["wall_seconds"])
             for r in runs if "finished_at" in r.result and "wall_seconds" in r.result]
    if timed:
        first = min(end - timedelta(seconds=s) for end, s in timed)
        span = max(end for end, _ in timed) - first
        text += (f"; the {len(timed)} that record their finish ran from {first:%Y-%m-%d %H:%M} "
                 f"UTC over {span.total_seconds() / 3600:.1f} h of wall time")
    machines = sorted({r.result["machine"] for r in runs if "machine" in r.result})
    if machines:
        text += "; on " + "; ".join(machines)
    return text + "."


def table1_markdown(groups: dict[Config, dict[str, list[Run]]],
                    paper: dict[Config, dict[str, str]]) -> str:
    runs = [r for methods in groups.values() for rs in methods.values() for r in rs]
    revisions = sorted({r.result.get("git_revision", "unknown")[:10] for r in runs})
    lines = [
        "# Table I: covrl against the paper",
        "",
        "Paper: R. W. Stallworth IV and E. J. Rodríguez-Seda, \"Decentralized Coverage Control "
        "for Multi-Agent Systems with Limited Connectivity Using Reinforcement Learning\", "
        "United States Naval Academy; Table I, values as printed (each an average over ten "
        "simulations, no interval given).",
        "",
        "covrl cells: **mean ± half-width of the 95% confidence interval** (Student's t, "
        "df = n − 1). For a learned method with two training seeds or more, n is the number "
        "of seeds and the values are each seed's mean over its evaluation episodes (the seed is "
        "the unit of replication); cells marked ᵉ (one seed, or a baseline, deterministic given "
        "the evaluation seed) are over the n evaluation episodes instead. The column *seeds × "
        "episodes* gives both; the spread over episodes is in the last table. Awareness is "
        "that of the "
        "agent with the highest mean awareness in each episode (Table I's agent); ξ is eq. (9), "
        "0–100. Bold: the best value of a column within a configuration (highest; lowest for "
        "revisit interval and collisions), ties at the printed precision all bold.",
        "",
        f"{len(runs)} runs; covrl revisions: {', '.join(revisions) or 'none'}. "
        + sweep_time(runs) + " Generated by `covrl-report`.",
        "",
        "## Table I: awareness and connectivity",
        "",
        *table_header(TABLE1),
    ]
    for config in sorted(set(groups) | set(paper)):
        lines += table_block(config, groups.get(config, {}), TABLE1, paper.get(config))
    lines += [
        "",
        "## Beyond the paper",
        "",
        "Fraction of steps with the whole team connected; fraction of cells whose Z exceeds 0.9 "
        "after the last step; mean over cells of the age of the last-visit record at the end "
        "(steps; never-visited cells count as the whole episode); collisions per episode "
        "(agent-steps flagged by (8e), collision resolution off as in section IV). Awareness "
        "values are the Table I agent's.",
        "",
        *table_header(EXTRAS),
    ]
    for config in sorted(groups):
        lines += table_block(config, groups[config], EXTRAS, None)
    lines += ["", "## Spread over evaluation episodes", "",
              "Standard deviation over the evaluation episodes of one run (one training seed, "
              "or a baseline), averaged over the runs: how much one policy's score moves with "
              "the initial conditions, apart from how much it moves with the training seed.",
              "", "| N | σ (m) | R (m) | method | runs | sd of mean Z | sd of ξ |",
              "|---|---|---|---|---|---|---|"]
    for config in sorted(groups):
        n, sigma, comm = config
        for method in method_order(groups[config]):
            runs = groups[config][method]
            lines.append(f"| {n} | {sigma:g} | {comm:g} | {method_label(method)} | {len(runs)} "
                         f"| {episode_sd(runs, 'mean_awareness'):.4f} | "
                         f"{episode_sd(runs, 'connectivity_score'):.2f} |")
    return "\n".join(lines) + "\n"


def transfer_cell(runs: Sequence[Run]) -> str:
    if not runs:
        return "—"
    z = statistics.fmean(pooled(runs, "mean_awareness"))
    xi = statistics.fmean(pooled(runs, "connectivity_score"))
    return f"{z:.3f} / {xi:.1f}"


def transfer_markdown(transfers: Sequence[Run],
                      groups: dict[Config, dict[str, list[Run]]]) -> str:
    """Policies trained on N agents run on M (``covrl-evaluate env.n_agents=M``), beside the
    baselines scored at each M, and the policy trained at M where there is one."""
    rows: dict[tuple, dict[int, list[Run]]] = defaultdict(lambda: defaultdict(list))
    for run in transfers:
        n = int(run.result["trained_env"]["n_agents"])
        rows[(run.method, n, *run.config[1:])][run.config[0]].append(run)
    ms = sorted({m for per_m in rows.values() for m in per_m})
    lines = ["# Train on N, run on M", "",
             "A policy trained with N agents, evaluated with M (`covrl-evaluate "
             "checkpoint=... env.n_agents=M`, the 10-episode protocol of section IV), beside "
             "the baselines scored at each M. Cells: mean awareness / ξ, means over training "
             "seeds × evaluation episodes. Generated by `covrl-report`.", "",
             "| policy | σ (m) | R (m) | " + " | ".join(f"M = {m}" for m in ms) + " |",
             "|" + "---|" * (3 + len(ms))]
    for (method, n, sigma, comm), per_m in sorted(rows.items()):
        seeds = max(len(runs) for runs in per_m.values())
        cells = [transfer_cell(per_m.get(m, [])) for m in ms]
        lines.append(f"| {method_label(method)}, trained on N = {n} ({seeds} seeds) | "
                     f"{sigma:g} | {comm:g} | " + " | ".join(cells) + " |")
    for sigma, comm in sorted({key[2:] for key in rows}):
        at = {m: groups.get((m, sigma, comm), {}) for m in ms}
        for method in method_order({name for methods in at.values() for name in methods}):
            cells = [transfer_cell(at[m].get(method, [])) for m in ms]
            label = method_label(method) + (", trained at M" if is_trained(method) else "")
            lines.append(f"| {label} | {sigma:g} | {comm:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def split_awareness(runs: Sequence[Run], step: int) -> tuple[list[float], list[float]]:
    """The Table I agent's mean awareness before and after ``step``, per episode: recorded
    by evaluations with failures, else from the awareness curves (``awareness_over_time``,
    kept by ``export_runs.py --curves``) of an evaluation without."""
    before = [v for v in pooled(runs, "awareness_before_failure") if v is not None]
    after = [v for v in pooled(runs, "awareness_after_failure") if v is not None]
    if before or after:
        return before, after
    curves = [c for run in runs for c in run.result.get("awareness_over_time", [])]
    return ([statistics.fmean(c[:step]) for c in curves if step > 0],
            [statistics.fmean(c[step:]) for c in curves if len(c) > step])


def robustness_cell(runs: Sequence[Run], step: int) -> str:
    if not runs:
        return "—"
    z = statistics.fmean(pooled(runs, "mean_awareness"))
    xi = statistics.fmean(pooled(runs, "connectivity_score"))
    cell = f"{z:.3f} / {xi:.1f}"
    before, after = split_awareness(runs, step)
    if after and before:
        cell += f" ({statistics.fmean(before):.3f} → {statistics.fmean(after):.3f})"
    return cell


Robustness = dict[Config, dict[str, dict[int, list[Run]]]]  # config -> method -> k -> runs


def failure_step_of(run: Run) -> int:
    return int((run.result.get("eval") or run.result["config"]["eval"])["failure_step"])


def group_failures(failing: Sequence[Run],
                   groups: dict[Config, dict[str, list[Run]]]) -> Robustness:
    """The runs with ``k`` agents failing per configuration and method, ``k = 0`` from the
    runs without failures; only methods with failing runs."""
    by_config: Robustness = defaultdict(lambda: defaultdict(lambda: defaultdict(list)))
    for run in failing:
        by_config[run.config][run.method][failures_of(run.result)].append(run)
    for config, methods in by_config.items():
        for method, per_k in methods.items():
            per_k[0] = groups.get(config, {}).get(method, [])
    return by_config


def robustness_markdown(failing: Sequence[Run],
                        groups: dict[Config, dict[str, list[Run]]]) -> str:
    """Each method of a configuration with 0, 1, 2 ... agents failing (``eval.failures``),
    the 0 column from the runs without failures."""
    steps = sorted({failure_step_of(r) for r in failing})
    lines = ["# Agents that fail", "",
             "The 10-episode protocol of section IV with k agents of each episode failing at "
             f"step {', '.join(map(str, steps))} (`eval.failures=k`; which agents, drawn from "
             "the evaluation seed, varies by episode): a failed agent holds, senses nothing and "
             "has no links. Cells: mean awareness of the best agent still working / ξ over the "
             "working agents, then (in brackets) that agent's mean awareness before → after the "
             "failure step (with no failure, the same two windows: awareness rises over the "
             "first steps of every episode, so compare each window down a column, not the "
             "two across); means over training seeds × evaluation episodes. Learned teams "
             "were trained without failures. Generated by `covrl-report`.", ""]
    by_config = group_failures(failing, groups)
    for config in sorted(by_config):
        ks = sorted({k for per_k in by_config[config].values() for k in per_k})
        lines += [f"## {fmt_config(config)}", "",
                  "| method | " + " | ".join(f"{k} failing" for k in ks) + " |",
                  "|" + "---|" * (1 + len(ks))]
        for method in method_order(by_config[config]):
            per_k = by_config[config][method]
            lines.append(f"| {method_label(method)} | "
                         + " | ".join(robustness_cell(per_k.get(k, []), steps[0])
                                      for k in ks) + " |")
        lines.append("")
    return "\n".join(lines)


# --- figures ---------------------------------------------------------------------------------

def fig4_reward(groups: dict[Config, dict[str, list[Run]]]) -> Figure | None:
    """Mean episode reward per agent against training episode, one line per learned method
    (mean over seeds, band min-max over seeds), for N = 4, sigma = 5, R = 15 if trained."""
    trained = {c: {m: rs for m, rs in ms.items() if m in LEARNED} for c, ms in groups.items()}
    trained = {c: ms for c, ms in trained.items() if ms}
    if not trained:
        return None
    config = FIG4_CONFIG if FIG4_CONFIG in trained else max(
        trained, key=lambda c: (c[0] == FIG4_CONFIG[0], sum(map(len, trained[c].values()))))
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.add_subplot()
    drawn = False
    for method in method_order(trained[config]):
        curves = [(read_reward_curve(run), run.max_steps) for run in trained[config][method]]
        curves = [(s / steps, v) for (s, v), steps in curves if len(s)]
        if not curves:
            continue
        # Seeds of one config log at the same frames; keep the episodes all of them reached.
        common = sorted(set.intersection(*(set(x) for x, _ in curves)))
        values = np.array([[dict(zip(x, v, strict=True))[e] for e in common] for x, v in curves])
        label = f"{method.upper()} ({len(curves)} seed{'s' if len(curves) > 1 else ''})"
        ax.plot(common, values.mean(0), color=COLOURS[method], label=label)
        if len(curves) > 1:
            ax.fill_between(common, values.min(0), values.max(0), color=COLOURS[method],
                            alpha=0.25, lw=0, label=f"{method.upper()} min–max over seeds")
        drawn = True
    if not drawn:
        return None
    ax.set_xlabel("training episode")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("episode reward per agent (mean over agents)")
    ax.set_title(f"Fig. 4: reward during training, {fmt_config(config)}")
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


def representative_run(methods: dict[str, list[Run]]) -> Run | None:
    """A trained team to show: IPPO if trained, else MAPPO, else the best baseline; of its
    runs, the seed with the highest mean awareness."""
    for method in (*LEARNED, best_baseline(methods)):
        runs = [r for r in methods.get(method, []) if (r.path / "eval_maps.npz").exists()]
        if runs:
            return max(runs, key=lambda r: r.result["mean_awareness"])
    return None


def run_label(run: Run) -> str:
    seed = "" if run.seed is None else f" seed {run.seed}"
    return f"{method_label(run.method).removeprefix('covrl ')}{seed}"


def fig5_awareness_maps(groups: dict[Config, dict[str, list[Run]]]) -> Figure | None:
    """Z of evaluation episode 0's Table I agent after the first and the last step, one row per
    configuration of :data:`FIG5_CONFIGS` that has a run with ``eval_maps.npz``."""
    rows = [(c, run) for c in FIG5_CONFIGS if (run := representative_run(groups.get(c, {})))]
    if not rows:
        return None
    fig = Figure(figsize=(7.2, 3.1 * len(rows) + 0.4), layout="constrained")
    axes = fig.subplots(len(rows), 2, squeeze=False)
    for (config, run), row in zip(rows, axes, strict=True):
        with np.load(run.path / "eval_maps.npz") as maps:
            agent = int(maps["best_agent"][0])
            first, final = maps["z_first"][0, agent], maps["z_final"][0, agent]
        env = run.result["config"]["env"]
        mu = float(env.get("cell_size", 1.0))
        h, w = first.shape
        for ax, z, when in zip(row, (first, final),
                               ("after step 1", f"after step {run.max_steps} (end)"), strict=True):
            image = ax.imshow(z, origin="lower", extent=(0, w * mu, 0, h * mu),
                              cmap=AWARENESS_CMAP, vmin=0.0, vmax=1.0, interpolation="nearest")
            ax.set_title(f"{fmt_config(config)}\n{run_label(run)}, agent {agent}: {when}",
                         fontsize=9)
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
    fig.colorbar(image, ax=axes, label="normalised awareness Z", shrink=0.8)
    fig.suptitle("Fig. 5: awareness map of the best-aware agent, evaluation episode 1")
    return fig


def fig6_awareness_over_time(groups: dict[Config, dict[str, list[Run]]]) -> Figure | None:
    """Mean Z of the Table I agent at each step, mean +- 1 std over all evaluation episodes
    (of all seeds), one panel per configuration of :data:`FIG6_CONFIGS` with results."""
    panels = [c for c in FIG6_CONFIGS if groups.get(c)]
    if not panels:
        return None
    fig = Figure(figsize=(4.2 * len(panels), 3.8), layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False, sharey=True)[0]
    for ax, config in zip(axes, panels, strict=True):
        methods = groups[config]
        baseline = best_baseline(methods)
        for method in (*LEARNED, baseline):
            curves = [c for run in methods.get(method, [])
                      for c in run.result.get("awareness_over_time", [])]
            if not curves:
                continue
            length = min(map(len, curves))
            z = np.array([c[:length] for c in curves])
            mean, std = z.mean(0), z.std(0)
            steps = np.arange(1, length + 1)
            colour = COLOURS.get(method, BASELINE_COLOUR)
            ax.plot(steps, mean, color=colour,
                    label=f"{method_label(method).removeprefix('covrl ')} (n = {len(z)})")
            ax.fill_between(steps, mean - std, mean + std, color=colour, alpha=0.2, lw=0)
        ax.set_title(fmt_config(config), fontsize=10)
        ax.set_xlabel(f"time step k ({STEP_SECONDS:g} s per step)")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, title="line: mean; band: ± 1 std", title_fontsize=8)
    axes[0].set_ylabel("mean normalised awareness Z of the best agent")
    fig.suptitle("Fig. 6: awareness over time over the evaluation episodes")
    return fig


def fig_robustness(failing: Sequence[Run],
                   groups: dict[Config, dict[str, list[Run]]]) -> Figure | None:
    """Mean Z of the Table I agent over time with 0, 1, 2 ... agents failing, one panel per
    method, for the first configuration with failing runs that kept their curves."""
    by_config = group_failures(failing, groups)
    for config in sorted(by_config):
        methods = [m for m in method_order(by_config[config]) if m != "random"]
        curves = {m: {k: [c for run in runs for c in run.result.get("awareness_over_time", [])]
                      for k, runs in sorted(by_config[config][m].items())} for m in methods}
        methods = [m for m in methods if all(curves[m].values())]
        if methods:
            break
    else:
        return None
    step = failure_step_of(next(r for r in failing if r.config == config))
    fig = Figure(figsize=(3.4 * len(methods), 3.4), layout="constrained")
    axes = fig.subplots(1, len(methods), squeeze=False, sharey=True)[0]
    for ax, method in zip(axes, methods, strict=True):
        for k, runs in curves[method].items():
            length = min(map(len, runs))
            mean = np.array([c[:length] for c in runs]).mean(0)
            ax.plot(np.arange(1, length + 1), mean, label=f"{k} failing (n = {len(runs)})")
        ax.axvline(step, color="black", lw=0.8, ls=":")
        ax.set_title(method_label(method).removeprefix("covrl "), fontsize=9)
        ax.set_xlabel("time step k")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("mean Z of the best working agent")
    fig.suptitle(f"Agents failing at step {step}: {fmt_config(config)}", fontsize=10)
    return fig


# --- writing ---------------------------------------------------------------------------------

def save_figure(fig: Figure, path: Path) -> None:
    write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))


def gif_name(run: Run) -> str:
    n, sigma, comm = run.config
    seed = "" if run.seed is None else f"_seed{run.seed}"
    return f"{run.method}_N{n}_sigma{sigma:g}_R{comm:g}{seed}.gif"


def thin_gif(src: Path, dst: Path, every: int) -> None:
    """Copy a GIF keeping every ``every``-th frame, each shown ``every`` times as long: the
    same rollout at a fraction of the size, for a committed report."""
    import imageio.v3 as iio

    if every == 1:
        shutil.copyfile(src, dst)
        return
    duration = iio.immeta(src).get("duration", 100) * every
    frames = iio.imread(src, index=None)[::every]
    iio.imwrite(dst, frames, extension=".gif", plugin="pillow", duration=duration, loop=0)


def best_rollout(methods: dict[str, list[Run]]) -> Run | None:
    """The run with a ``rollout.gif`` of the learned method with the higher mean awareness
    (its best seed)."""
    learned = {m: rs for m, rs in methods.items() if m in LEARNED}
    if not learned:
        return None
    method = max(method_order(learned), key=lambda m: pooled_mean(learned[m]))
    runs = [r for r in learned[method] if (r.path / "rollout.gif").exists()]
    return max(runs, key=lambda r: r.result["mean_awareness"]) if runs else None


def copy_gifs(groups: dict[Config, dict[str, list[Run]]], out: Path,
              gif_every: int = 1) -> list[Path]:
    """Per configuration, :func:`best_rollout`'s GIF thinned to every ``gif_every``-th
    frame, into ``out / gifs``."""
    written = []
    for config in sorted(groups):
        run = best_rollout(groups[config])
        if run is None:
            continue
        target = out / "gifs" / gif_name(run)
        write_atomic(target, lambda tmp, src=run.path / "rollout.gif":
                     thin_gif(src, tmp, gif_every))
        written.append(target)
    return written


def gif_strip(src: Path, dst: Path, n_frames: int = 5) -> None:
    """``n_frames`` evenly spaced frames of a GIF, first and last included, side by side in
    one PNG: a rollout that fits in a committed report."""
    import imageio.v3 as iio

    frames = iio.imread(src, index=None)
    pick = np.linspace(0, len(frames) - 1, min(n_frames, len(frames))).round().astype(int)
    iio.imwrite(dst, np.concatenate([frames[i][..., :3] for i in pick], axis=1),
                extension=".png")


def write_strip(groups: dict[Config, dict[str, list[Run]]], out: Path) -> list[Path]:
    """``rollout_strip.png`` of the paper preset's best rollout (else the first config's)."""
    for config in sorted(groups, key=lambda c: (c != PRESET, c)):
        run = best_rollout(groups[config])
        if run is not None:
            target = out / "rollout_strip.png"
            write_atomic(target, lambda tmp, src=run.path / "rollout.gif": gif_strip(src, tmp))
            return [target]
    return []


def write_report(dirs: Iterable[Path], out: Path, log=print, gifs: bool = False,
                 gif_every: int = 1) -> list[Path]:
    """Every output of the report into ``out`` (GIFs only with ``gifs``); returns the paths
    written."""
    from covrl import aggregate  # it builds on this module's readers
    runs = find_runs(dirs)
    if not runs:
        raise SystemExit("covrl-report: no results.json under " + ", ".join(map(str, dirs)))
    groups = group_runs(runs)
    out.mkdir(parents=True, exist_ok=True)
    table = table1_markdown(groups, load_paper_table())
    write_atomic(out / "table1.md", lambda tmp: tmp.write_text(table, encoding="utf-8"))
    written = [out / "table1.md"]
    transfers = find_transfers(dirs)
    if transfers:
        text = transfer_markdown(transfers, groups)
        write_atomic(out / "transfer.md", lambda tmp: tmp.write_text(text, encoding="utf-8"))
        written.append(out / "transfer.md")
    if len(aggregate.tasks_of(groups)) >= 2:
        found = aggregate.estimates(groups)
        text = aggregate.aggregate_markdown(groups, load_paper_table(), found)
        write_atomic(out / "aggregate.md", lambda tmp: tmp.write_text(text, encoding="utf-8"))
        written.append(out / "aggregate.md")
        fig = aggregate.aggregate_figure(found)
        if fig is not None:
            save_figure(fig, out / "aggregate.png")
            written.append(out / "aggregate.png")
    failing = find_failures(dirs)
    if failing:
        text = robustness_markdown(failing, groups)
        write_atomic(out / "robustness.md", lambda tmp: tmp.write_text(text, encoding="utf-8"))
        written.append(out / "robustness.md")
        fig = fig_robustness(failing, groups)
        if fig is not None:
            save_figure(fig, out / "robustness.png")
            written.append(out / "robustness.png")
    figures = (("fig4_reward.png", fig4_reward, "no training run with logged rewards"),
               ("fig5_awareness_maps.png", fig5_awareness_maps,
                "no eval_maps.npz for " + "; ".join(map(fmt_config, FIG5_CONFIGS))),
               ("fig6_awareness_over_time.png", fig6_awareness_over_time,
                "no results for " + "; ".join(map(fmt_config, FIG6_CONFIGS))))
    for name, make, missing in figures:
        fig = make(groups)
        if fig is None:
            log(f"skipped {name}: {missing}")
            continue
        save_figure(fig, out / name)
        written.append(out / name)
    written += write_strip(groups, out)
    if gifs:
        written += copy_gifs(groups, out, gif_every)
    log(f"{len(runs)} runs in {len(groups)} configurations")
    for path in written:
        log(f"wrote {path}")
    return written


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="covrl-report",
        description="Table I (against the paper's values), Figs. 4-6 and rollout GIFs from the "
                    "results.json files of trainings and baseline evaluations.")
    parser.add_argument("dirs", nargs="+", type=Path, metavar="DIR",
                        help="folders searched recursively for results.json")
    parser.add_argument("--out", type=Path, default=Path("report"),
                        help="output folder (default: ./report)")
    parser.add_argument("--gifs", action="store_true",
                        help="also copy one rollout GIF per configuration into OUTDIR/gifs/ "
                             "(large: docs/results/gifs/ is ignored by git)")
    parser.add_argument("--gif-every", type=int, default=1, metavar="K",
                        help="with --gifs, keep every K-th frame (default: 1, all)")
    args = parser.parse_args(argv)
    if args.gif_every < 1:
        parser.error(f"--gif-every={args.gif_every} is not allowed: it must be >= 1")
    write_report(args.dirs, args.out, gifs=args.gifs, gif_every=args.gif_every)


if __name__ == "__main__":
    main()
