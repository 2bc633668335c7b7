"""Reading runs: every ``results.json`` (and ``evaluation.json``) under some folders, each a
:class:`Run` named by :func:`covrl.analysis.methods.method_of`, and the scalars a training
logged (TensorBoard events, the CSV logger's files, or a committed run's one ``scalars.csv``).

A training folder holds ``results.json`` with ``tb/`` or ``logs/`` (or ``scalars.csv``),
``eval_maps.npz`` and ``rollout.gif`` beside it; a baseline evaluation only ``results.json``.
"""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from covrl.analysis.methods import Method, method_of
from covrl.metrics import METRICS

Config = tuple[int, float, float]  # (N, sigma in m, R in m)
PRESET: Config = (4, 5.0, 15.0)  # the paper preset: covrl-train with no overrides
TABLE1_KEYS = tuple(k for k, m in METRICS.items() if m.table == "table1")


def config_of(env: dict, source: Path) -> Config:
    """A run's ``(N, sigma, R)``; the tables group runs by one sigma per team."""
    sigma = env["sensing_radius"]
    if isinstance(sigma, list):
        raise SystemExit(f"covrl-report: {source} has one sensing radius per agent "
                         f"({sigma}); the report's tables group runs by a single sigma")
    return int(env["n_agents"]), float(sigma), float(env["comm_range"])


@dataclass(frozen=True)
class Run:
    """One results.json (or evaluation.json) and the folder it lies in."""

    path: Path
    method: Method
    config: Config
    result: dict

    @property
    def seed(self):
        return self.result.get("config", {}).get("train", {}).get("seed")

    @property
    def max_steps(self) -> int:
        return int(self.result["config"]["env"]["max_steps"])


def read_runs(dirs: Iterable[Path], name: str, keep=lambda result: True) -> list[Run]:
    """A :class:`Run` of every file ``name`` under ``dirs`` (recursively) whose contents
    ``keep`` accepts, each folder once; files without a config (an ``evaluation.json`` of an
    older ``covrl-evaluate``) name no method and are left out."""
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
            if "config" not in result or not keep(result):
                continue
            runs.append(Run(folder, method_of(result),
                            config_of(result["config"]["env"], file), result))
    return runs


def failures_of(result: dict) -> int:
    """How many agents fail in each episode of the evaluation a result is of (0 for results
    older than the option): ``covrl-evaluate`` records its ``eval`` beside the training's
    config, the other entry points inside it."""
    eval_cfg = result.get("eval") or result.get("config", {}).get("eval", {})
    return int(eval_cfg.get("failures") or 0)


def failure_step_of(run: Run) -> int:
    return int((run.result.get("eval") or run.result["config"]["eval"])["failure_step"])


def find_runs(dirs: Iterable[Path]) -> list[Run]:
    """Every ``results.json`` under ``dirs`` of an evaluation without failures: trainings
    and baseline evaluations (those with failures are :func:`find_failures`')."""
    return read_runs(dirs, "results.json", keep=lambda result: failures_of(result) == 0)


def protocol_of(result: dict) -> tuple:
    """The start states and moves a result was scored with: ``(eval seed, episodes, sampled
    moves)``."""
    eval_cfg = result.get("eval") or result["config"]["eval"]
    return int(eval_cfg["seed"]), int(eval_cfg["episodes"]), bool(eval_cfg["sample"])


def find_evaluated(dirs: Iterable[Path]) -> list[Run]:
    """The trained policies scored by ``covrl-evaluate`` (``evaluation.json`` on the env they
    were trained on, no agent failing: e.g. on the test start states, ``eval=test``) in place
    of their trainings' ``results.json``, and the baselines' ``results.json``; all of them
    scored on one protocol (:func:`protocol_of`), else a ``SystemExit`` that lists them."""
    policies = read_runs(dirs, "evaluation.json", keep=lambda result: failures_of(result) == 0
                         and not result.get("env_overrides"))
    runs = [*policies, *(run for run in find_runs(dirs) if not run.method.trained)]
    protocols = {protocol_of(run.result) for run in runs}
    if len(protocols) > 1:
        raise SystemExit("covrl-report --evaluations: the runs were scored on different start "
                         "states, (eval seed, episodes, sampled moves): "
                         + ", ".join(map(str, sorted(protocols))))
    return runs


def find_failures(dirs: Iterable[Path]) -> list[Run]:
    """Results (``results.json`` of baselines, ``evaluation.json`` of saved policies) of
    evaluations in which agents fail, at the number of agents they were trained with."""
    def keep(result):
        return failures_of(result) > 0 and "n_agents" not in result.get("env_overrides", {})

    return [*read_runs(dirs, "results.json", keep), *read_runs(dirs, "evaluation.json", keep)]


def find_transfers(dirs: Iterable[Path]) -> list[Run]:
    """``covrl-evaluate`` results (``evaluation.json``) of a policy run with another number of
    agents than it was trained with; ``Run.config`` is the evaluated one."""
    return read_runs(dirs, "evaluation.json", keep=lambda result: failures_of(result) == 0
                     and "n_agents" in result.get("env_overrides", {}))


Groups = dict[Config, dict[Method, list[Run]]]


def group_runs(runs: Iterable[Run]) -> Groups:
    """``config -> method -> runs``, the methods of each configuration in their stable order."""
    groups: dict = defaultdict(lambda: defaultdict(list))
    for run in runs:
        groups[run.config][run.method].append(run)
    return {c: dict(sorted(ms.items())) for c, ms in groups.items()}


def load_paper_table(path: Path | None = None) -> dict[Config, dict[str, str]]:
    """The paper's Table I: config -> metric key -> the value as printed."""
    source = resources.files("covrl") / "data" / "paper_table1.csv" if path is None else path
    with source.open(encoding="utf-8") as handle:
        rows = csv.DictReader(line for line in handle if not line.startswith("#"))
        return {(int(r["n_agents"]), float(r["sensing_radius"]), float(r["comm_range"])):
                {k: r[k] for k in TABLE1_KEYS} for r in rows}


def _tensorboard_scalars(files: list[Path]) -> dict[str, dict[int, float]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    scalars: dict[str, dict[int, float]] = defaultdict(dict)
    for file in files:  # a resumed run appends a new events file; later steps win
        acc = EventAccumulator(str(file), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            scalars[tag].update((e.step, e.value) for e in acc.Scalars(tag))
    return scalars


def read_scalars(run: Run, prefix: str = "") -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``tag -> (frames, value)`` of every logged training scalar whose tag starts with
    ``prefix`` (``"reward_terms/"``), from whichever of the three forms the run has; empty if
    it logged none."""
    points: dict[str, dict[int, float]] = defaultdict(dict)
    events = sorted((run.path / "tb").rglob("events.out.tfevents.*"))
    if (run.path / "scalars.csv").exists():
        with open(run.path / "scalars.csv", newline="") as f:
            for row in csv.DictReader(f):
                for tag, value in row.items():
                    if tag != "frames" and tag.startswith(prefix) and value:
                        points[tag][int(float(row["frames"]))] = float(value)
    elif events:
        points.update({t: p for t, p in _tensorboard_scalars(events).items()
                       if t.startswith(prefix)})
    else:
        for file in sorted((run.path / "logs").rglob("scalars/**/*.csv")):
            tag = file.relative_to(next(p for p in file.parents if p.name == "scalars"))
            tag = tag.with_suffix("").as_posix()
            if not tag.startswith(prefix):
                continue
            for line in file.read_text().splitlines():
                if line.strip():
                    step, value = line.split(",")[:2]
                    points[tag][int(float(step))] = float(value)
    out = {}
    for tag, by_step in sorted(points.items()):
        steps = np.array(sorted(by_step), dtype=float)
        out[tag] = steps, np.array([by_step[int(s)] for s in steps], dtype=float)
    return out


def read_curve(run: Run, tag: str = "episode_reward/mean") -> tuple[np.ndarray, np.ndarray]:
    """``(frames, value)`` of one logged training scalar; empty arrays if the run has none."""
    empty = np.array([], dtype=float)
    return read_scalars(run, tag).get(tag, (empty, empty))
