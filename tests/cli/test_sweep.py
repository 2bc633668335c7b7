"""The Table I sweep: its grid, its launchers, and re-runs that skip finished runs."""

import json
import os
import subprocess
import sys

import pytest
from omegaconf import OmegaConf

from covrl.learning.loop import train


def test_table1_sweeps_the_paper_grid_for_both_algorithms(cfg_of):
    cfg = cfg_of("experiment=table1", return_hydra_config=True)
    params = cfg.hydra.sweeper.params
    assert params["env.n_agents"] == "2,4,6"
    assert params["env.sensing_radius"] == "5.0,7.0"
    assert params["env.comm_range"] == "5.0,15.0"
    assert params["algo"] == "ippo,mappo"
    assert cfg.hydra.sweep.dir == "multirun/table1"  # fixed, so a re-run finds its runs


@pytest.mark.parametrize("launcher, target", [
    ("local", "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"),
    ("slurm", "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"),
    ("slurm_local", "hydra_plugins.hydra_submitit_launcher.submitit_launcher.LocalLauncher"),
    ("ray", "hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher"),
])
def test_launcher_configs_compose(launcher, target, cfg_of):
    cfg = cfg_of("experiment=table1", f"hydra/launcher={launcher}", return_hydra_config=True)
    assert cfg.hydra.launcher._target_ == target
    if launcher == "local":
        assert cfg.hydra.launcher.n_jobs == 2


def test_a_finished_run_is_skipped(tmp_path, tiny_cfg):
    cfg = tiny_cfg()
    (tmp_path / "results.json").write_text(json.dumps({"mean_awareness": 0.5}))
    assert train(cfg, tmp_path) == {"mean_awareness": 0.5}
    assert not (tmp_path / "checkpoints").exists()


def test_submitit_sweep_runs_locally_and_a_rerun_skips(tmp_path, tiny_overrides):
    cmd = [sys.executable, "-m", "covrl.cli.train", "-m", "hydra/launcher=slurm_local",
           "train.seed=0,1", f"hydra.sweep.dir={tmp_path}", *tiny_overrides(), "threads=1"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    results = sorted(tmp_path.glob("*/results.json"))
    assert len(results) == 2
    stamps = [p.stat().st_mtime_ns for p in results]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    assert [p.stat().st_mtime_ns for p in results] == stamps


def test_ray_sweep_runs_on_a_local_ray_instance(tmp_path, tiny_overrides):
    """hydra/launcher=ray with no address starts Ray on this machine, as a cluster's head
    would run the jobs (docs/cluster.md)."""
    pytest.importorskip("hydra_plugins.hydra_ray_launcher")
    cmd = [sys.executable, "-m", "covrl.cli.train", "-m", "hydra/launcher=ray",
           "+hydra.launcher.ray.init.include_dashboard=false", "train.seed=0,1",
           f"hydra.sweep.dir={tmp_path}", *tiny_overrides(), "threads=1"]
    env = {**os.environ, "RAY_ADDRESS": ""}  # not a cluster the caller's shell names
    subprocess.run(cmd, check=True, capture_output=True, timeout=300, env=env)
    results = sorted(tmp_path.glob("*/results.json"))
    assert [p.parent.name[-5:] for p in results] == ["seed0", "seed1"]
    assert all(json.loads(p.read_text())["frames"] > 0 for p in results)


def test_the_tuning_experiment_searches_ppo_with_optuna(cfg_of):
    cfg = cfg_of("experiment=tune", return_hydra_config=True)
    assert cfg.hydra.sweeper._target_.endswith("OptunaSweeper")
    assert cfg.hydra.sweeper.direction == "maximize"
    assert {"train.lr", "train.epochs", "train.entropy_coef", "train.minibatch_size",
            "train.lmbda", "train.clip_epsilon", "train.value_norm"} <= set(
        cfg.hydra.sweeper.params)


def test_a_trials_dir_name_holds_every_searched_value(cfg_of):
    """The trial dir is named by the searched values (so a resumed search finds its finished
    trials): a searched key left out of the name would let two trials share a dir."""
    cfg = cfg_of("experiment=tune", return_hydra_config=True)
    subdir = OmegaConf.to_container(cfg.hydra.sweep, resolve=False)["subdir"]
    assert all("${" + key + "}" in subdir for key in cfg.hydra.sweeper.params)


def test_the_training_app_returns_its_objective(tmp_path, tiny_overrides):
    """What the Optuna sweeper maximises: main() returns the run's mean awareness."""
    cmd = [sys.executable, "-m", "covrl.cli.train", "-m", "experiment=tune",
           "hydra.sweeper.n_trials=1", f"hydra.sweep.dir={tmp_path}", *tiny_overrides(),
           "train.epochs=1", "threads=1"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    best = (tmp_path / "optimization_results.yaml").read_text()
    [trial] = tmp_path.glob("*/results.json")
    result = json.loads(trial.read_text())
    assert f"best_value: {result['mean_awareness']}" in best
    assert trial.parent.name.startswith(f"lr{result['config']['train']['lr']}_")


def test_a_tuning_search_cut_short_resumes(tmp_path, tiny_overrides):
    """The same command again replays the seeded sampler: the finished trial returns its
    results.json unchanged, and the search goes on with a new one."""
    def search(trials):
        cmd = [sys.executable, "-m", "covrl.cli.train", "-m", "experiment=tune",
               f"hydra.sweeper.n_trials={trials}", f"hydra.sweep.dir={tmp_path}",
               *tiny_overrides(), "train.epochs=1", "threads=1"]
        subprocess.run(cmd, check=True, capture_output=True, timeout=300)
        return {p: p.stat().st_mtime_ns for p in tmp_path.glob("*/results.json")}

    first = search(1)
    second = search(2)
    assert len(first) == 1 and len(second) == 2
    assert all(second[p] == stamp for p, stamp in first.items())
