"""The baseline runner: config composition, results.json, skipping, multirun subdirs."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hydra.errors import ConfigCompositionException

from covrl.baselines import BASELINES
from covrl.cli.baseline import make_baseline, run

EVALUATE_KEYS = {"min_awareness", "max_awareness", "mean_awareness", "connectivity_score",
                 "connected_fraction", "P(c)", "per_episode", "awareness_over_time",
                 "eval_seconds"}


def test_defaults_are_the_paper_preset_and_the_greedy_baseline(cfg_of):
    cfg = cfg_of(name="baseline")
    assert cfg.baseline.name == "greedy" and cfg.baseline.gamma == 0.7
    assert (cfg.env.n_agents, cfg.env.sensing_radius, cfg.env.comm_range) == (4, 5.0, 15.0)
    assert list(cfg.env.grid_size) == [30, 30] and cfg.env.max_steps == 500
    assert cfg.eval.episodes == 10 and cfg.eval.seed == 1000
    assert not cfg.eval.collision_resolution


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_each_baseline_composes_and_builds(name, cfg_of):
    cfg = cfg_of(f"baseline={name}", "env.n_agents=6", name="baseline")
    assert cfg.baseline.name == name and cfg.env.n_agents == 6
    assert isinstance(make_baseline(cfg), BASELINES[name].build)


@pytest.mark.parametrize("override", ["baseline=spiral", "baseline.gama=0.5",
                                      "baseline=random baseline.gamma=0.5",
                                      "baseline.gamma=high", "treads=1"])
def test_typos_fail_at_composition(override, cfg_of):
    with pytest.raises(ConfigCompositionException):
        cfg_of(*override.split(), name="baseline")


def test_run_in_process_for_every_baseline(tmp_path, tiny_cfg):
    for name in BASELINES:
        result = run(tiny_cfg(f"baseline={name}", name="baseline"), tmp_path / name)
        written = json.loads((tmp_path / name / "results.json").read_text())
        assert written["method"] == name == result["method"]
        assert written["mean_awareness"] == pytest.approx(result["mean_awareness"])


def test_cli_writes_results_and_skips_when_they_exist(tmp_path, tiny_overrides):
    run_dir = tmp_path / "run"
    script = Path(sys.executable).parent / "covrl-baseline"  # the console entry point
    cmd = [str(script), "baseline=lawnmower", *tiny_overrides("baseline"), "threads=1",
           f"hydra.run.dir={run_dir}"]
    subprocess.run(cmd, check=True, capture_output=True)
    path = run_dir / "results.json"
    result = json.loads(path.read_text())
    assert EVALUATE_KEYS <= set(result)
    assert result["method"] == "lawnmower" and result["wall_seconds"] > 0
    assert result["git_revision"] != ""
    assert result["config"]["env"]["grid_size"] == [6, 6]
    assert result["config"]["baseline"] == {"name": "lawnmower"}
    assert len(result["per_episode"]["mean_awareness"]) == 2
    before = path.stat().st_mtime_ns
    again = subprocess.run(cmd, check=True, capture_output=True, text=True)
    assert "skip" in again.stdout and path.stat().st_mtime_ns == before


def test_multirun_subdir_names_baseline_and_configuration(cfg_of):
    cfg = cfg_of("baseline=random", "env.n_agents=6", "env.sensing_radius=7",
                 "env.comm_range=5", name="baseline", return_hydra_config=True)
    # sigma as typed (it may be a list, one per agent, so the schema does not make it a float)
    assert cfg.hydra.sweep.subdir == "random_N6_s7_R5.0"


def test_a_run_records_the_revision_it_started_with(tmp_path, tiny_cfg, monkeypatch):
    """A run that outlasts a commit ran the code of its start: ``git_revision`` is the one of
    then, not of when it finished."""
    from covrl import runs

    revisions = iter(["abc", "def"])  # at the start, and at any later call
    monkeypatch.setattr(runs, "git_revision", lambda: next(revisions))
    cfg = tiny_cfg(name="baseline")
    result = runs.run_once(cfg, tmp_path, "lawnmower", lambda: {k: 0.5 for k in runs.TABLE1})
    assert result["git_revision"] == "abc"
    assert json.loads((tmp_path / "results.json").read_text())["git_revision"] == "abc"
    assert next(revisions) == "def"  # asked once, at the start
