"""``covrl-baseline``: score a non-learned controller with the evaluation of the learned
policies.

``covrl-baseline baseline=greedy env.n_agents=6`` writes ``results.json`` (everything
:func:`covrl.evaluation.rollout.evaluate` returns, plus what :func:`covrl.runs.run_once`
records) into the Hydra run dir, and does nothing if it is already there, so an interrupted
multirun can simply be started again. The twelve paper configurations for every baseline::

    covrl-baseline -m baseline=random,lawnmower,greedy,formation,formation_local,formation_tree \\
        env.n_agents=2,4,6 env.sensing_radius=5,7 env.comm_range=5,15
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from covrl import config as config_module
from covrl.baselines import BASELINES
from covrl.cli.errors import readable_errors
from covrl.config import CONF_DIR, validate_run
from covrl.envs import CoverageEnv
from covrl.envs.coverage import env_kwargs
from covrl.evaluation.rollout import evaluate
from covrl.runs import run_once, start


def make_baseline(cfg: DictConfig, device: str = "cpu"):
    """The controller ``cfg.baseline`` names, built for the env it is scored in (``cfg.env``
    with the evaluation's collision rule)."""
    params = OmegaConf.to_container(cfg.baseline, resolve=True)
    name = params.pop("name")
    if name not in BASELINES:
        raise ValueError(f"baseline.name={name!r} is not allowed: baseline.name must be one "
                         f"of {tuple(BASELINES)}")
    # the env it acts in: the evaluation's collision rule (a planning controller simulates it)
    probe = CoverageEnv(num_envs=1, device=device, **env_kwargs(
        cfg.env, collision_resolution=cfg.eval.collision_resolution))
    return BASELINES[name].build(probe, **params)


def run(cfg: DictConfig, run_dir: Path) -> dict:
    """Evaluate the baseline into ``run_dir / "results.json"``; returns the payload (the
    existing one if the run is done)."""
    return run_once(cfg, run_dir, cfg.baseline.name, lambda: evaluate(
        make_baseline(cfg, cfg.device), cfg.env, cfg.eval, cfg.device, run_dir))


config_module.register()


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="baseline")
@readable_errors("covrl-baseline")
def main(cfg: DictConfig) -> None:
    validate_run(cfg)
    start(cfg)
    run(cfg, Path(HydraConfig.get().runtime.output_dir))


if __name__ == "__main__":
    main()
