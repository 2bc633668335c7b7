"""The baseline runner: config composition, results.json, skipping, multirun subdirs."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException

from covrl.baselines import BASELINES
from covrl.baselines.run import make_baseline, run
from covrl.config import register

CONF = str(Path(__file__).resolve().parents[2] / "conf")
TINY = ["env.grid_size=[6,6]", "env.max_steps=10", "eval.episodes=2", "eval.gif=false",
        "threads=1"]
EVALUATE_KEYS = {"min_awareness", "max_awareness", "mean_awareness", "connectivity_score",
                 "connected_fraction", "P(c)", "per_episode", "awareness_over_time",
                 "eval_seconds"}

register()


def cfg_of(*overrides):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("baseline", overrides=list(overrides))


def test_defaults_are_the_paper_preset_and_the_greedy_baseline():
    cfg = cfg_of()
    assert cfg.baseline.name == "greedy" and cfg.baseline.gamma == 0.7
    assert (cfg.env.n_agents, cfg.env.sensing_radius, cfg.env.comm_range) == (4, 5.0, 15.0)
    assert list(cfg.env.grid_size) == [30, 30] and cfg.env.max_steps == 500
    assert cfg.eval.episodes == 10 and cfg.eval.seed == 1000
    assert not cfg.eval.collision_resolution


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_each_baseline_composes_and_builds(name):
    cfg = cfg_of(f"baseline={name}", "env.n_agents=6")
    assert cfg.baseline.name == name and cfg.env.n_agents == 6
    assert isinstance(make_baseline(cfg), BASELINES[name])


@pytest.mark.parametrize("override", ["baseline=spiral", "baseline.gama=0.5",
                                      "baseline=random baseline.gamma=0.5",
                                      "baseline.gamma=high", "treads=1"])
def test_typos_fail_at_composition(override):
    with pytest.raises(ConfigCompositionException):
        cfg_of(*override.split())


def test_run_in_process_for_every_baseline(tmp_path):
    for name in BASELINES:
        result = run(cfg_of(f"baseline={name}", *TINY), tmp_path / name)
        written = json.loads((tmp_path / name / "results.json").read_text())
        assert written["method"] == name == result["method"]
        assert written["mean_awareness"] == pytest.approx(result["mean_awareness"])


def test_cli_writes_results_and_skips_when_they_exist(tmp_path):
    run_dir = tmp_path / "run"
    cmd = [sys.executable, "-m", "covrl.baselines.run", "baseline=lawnmower", *TINY,
           f"hydra.run.dir={run_dir}"]
    subprocess.run(cmd, check=True, capture_output=True)
    path = run_dir / "results.json"
    result = json.loads(path.read_text())
    assert EVALUATE_KEYS <= set(result)
    assert result["method"] == "lawnmower" and result["wall_seconds"] > 0
    assert result["config"]["env"]["grid_size"] == [6, 6]
    assert result["config"]["baseline"] == {"name": "lawnmower"}
    assert len(result["per_episode"]["mean_awareness"]) == 2
    before = path.stat().st_mtime_ns
    again = subprocess.run(cmd, check=True, capture_output=True, text=True)
    assert "skip" in again.stdout and path.stat().st_mtime_ns == before


def test_multirun_subdir_names_baseline_and_configuration():
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("baseline", overrides=["baseline=random", "env.n_agents=6",
                                             "env.sensing_radius=7", "env.comm_range=5"],
                      return_hydra_config=True)
    assert cfg.hydra.sweep.subdir == "random_N6_s7.0_R5.0"
