"""The Table I sweep: its grid, its launchers, and re-runs that skip finished runs."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from covrl.config import register
from covrl.train import train

CONF = str(Path(__file__).resolve().parent.parent / "conf")
TINY = ["env.grid_size=[5,5]", "env.max_steps=6", "env.sensing_radius=1.5",
        "env.comm_range=3", "env.n_agents=2", "train.episodes=2", "train.num_envs=2",
        "train.minibatch_size=6", "train.epochs=1", "model.num_cells=[8]",
        "eval.episodes=1", "eval.gif=false", "train.threads=1"]

register()


def hydra_cfg(*overrides):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("config", overrides=list(overrides), return_hydra_config=True)


def test_table1_sweeps_the_paper_grid_for_both_algorithms():
    cfg = hydra_cfg("experiment=table1")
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
])
def test_launcher_configs_compose(launcher, target):
    cfg = hydra_cfg("experiment=table1", f"hydra/launcher={launcher}")
    assert cfg.hydra.launcher._target_ == target
    if launcher == "local":
        assert cfg.hydra.launcher.n_jobs == 2


def test_a_finished_run_is_skipped(tmp_path):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("config", overrides=TINY)
    (tmp_path / "results.json").write_text(json.dumps({"mean_awareness": 0.5}))
    assert train(cfg, tmp_path) == {"mean_awareness": 0.5}
    assert not (tmp_path / "checkpoints").exists()


def test_submitit_sweep_runs_locally_and_a_rerun_skips(tmp_path):
    cmd = [sys.executable, "-m", "covrl.train", "-m", "hydra/launcher=slurm_local",
           "train.seed=0,1", f"hydra.sweep.dir={tmp_path}", *TINY]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    results = sorted(tmp_path.glob("*/results.json"))
    assert len(results) == 2
    stamps = [p.stat().st_mtime_ns for p in results]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    assert [p.stat().st_mtime_ns for p in results] == stamps
