"""Hand-made run folders for the analysis tests: known per-episode numbers, configs composed
from the frozen recipes (or a baseline's), no training."""

import json
from pathlib import Path

import numpy as np
import pytest

from covrl.analysis.recipes import frozen_recipes
from covrl.metrics import METRICS

KEYS = tuple(METRICS)  # every registered metric: a new one is in every hand-made run


def _recipe_config(recipe: str, algo: str) -> dict:
    """The env, model, train and algo sections of a run of a frozen recipe."""
    sections = next(r for r in frozen_recipes() if r.name == recipe).sections
    return {**json.loads(json.dumps(sections)), "algo": {"name": algo}}


def _make_run(root: Path, name: str, method: str, config=(4, 5.0, 15.0), seed=0, *,
             recipe="paper", training=None, max_steps=6, **per_episode):
    """A run folder with a results.json whose per-episode values are ``per_episode`` (3
    episodes; keys not given get a constant). ``method``: an algorithm (a run of ``recipe``)
    or a baseline's name."""
    training = method in ("ippo", "mappo") if training is None else training
    n, sigma, comm = config
    episodes = {k: [0.5, 0.5, 0.5] for k in KEYS}
    episodes.update(per_episode)
    result = {k: float(np.mean(v)) for k, v in episodes.items()}
    result["per_episode"] = {**episodes, "best_agent": [0, 0, 0]}
    result["awareness_over_time"] = [[0.1 * (t + 1) * (1 + e) / 3 for t in range(max_steps)]
                                     for e in range(3)]
    result["method"] = method
    env = {"n_agents": n, "sensing_radius": sigma, "comm_range": comm, "grid_size": [5, 4],
           "max_steps": max_steps}
    if training:
        cfg = _recipe_config(recipe, method)
        cfg["env"].update(env)
        cfg["train"]["seed"] = seed
        result["config"] = cfg
        result.update(frames=24, iterations=2, wall_seconds=1.0, git_revision="abc1234567")
    else:
        result["config"] = {"env": env, "baseline": {"name": method}}
    run = root / name
    run.mkdir(parents=True)
    (run / "results.json").write_text(json.dumps(result))
    return run


def _edit_result(run: Path, edit) -> None:
    result = json.loads((run / "results.json").read_text())
    edit(result)
    (run / "results.json").write_text(json.dumps(result))


def _row_cells(table: str, prefix: str) -> list[str]:
    """The cells of the first table row that starts with ``prefix``."""
    line = next(line for line in table.splitlines() if line.startswith(prefix))
    return [cell.strip() for cell in line.strip("|").split("|")]


@pytest.fixture
def recipe_config():
    """``recipe_config(recipe, algo)``: the config sections of a run of a frozen recipe."""
    return _recipe_config


@pytest.fixture
def make_run():
    """``make_run(root, name, method, config=(4, 5.0, 15.0), seed=0, recipe="paper", ...)``."""
    return _make_run


@pytest.fixture
def edit_result():
    """``edit_result(run_folder, edit)``: ``edit(result)`` on its results.json in place."""
    return _edit_result


@pytest.fixture
def row_cells():
    """``row_cells(table, prefix)``: the cells of the first row starting with ``prefix``."""
    return _row_cells


@pytest.fixture
def sweep(tmp_path):
    """Config (4, 5, 15): paper IPPO with 2 seeds x 3 episodes, paper MAPPO 1 seed, greedy."""
    root = tmp_path / "sweep"
    _make_run(root, "ippo_s0", "ippo", seed=0, mean_awareness=[0.60, 0.62, 0.64],
             connectivity_score=[80.0, 85.0, 90.0], revisit_interval=[4.0, 5.0, 6.0],
             collisions=[1.0, 2.0, 3.0])
    _make_run(root, "ippo_s1", "ippo", seed=1, mean_awareness=[0.66, 0.68, 0.70],
             connectivity_score=[80.0, 85.0, 90.0], revisit_interval=[4.0, 5.0, 6.0],
             collisions=[1.0, 2.0, 3.0])
    _make_run(root, "mappo_s0", "mappo", mean_awareness=[0.50, 0.55, 0.60],
             connectivity_score=[95.0, 95.0, 95.0], revisit_interval=[2.0, 2.0, 2.0],
             collisions=[5.0, 5.0, 5.0])
    _make_run(root / "baselines", "greedy", "greedy", mean_awareness=[0.30, 0.30, 0.30],
             revisit_interval=[9.0, 9.0, 9.0], collisions=[0.0, 0.0, 0.0])
    return root
