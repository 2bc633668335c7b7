"""Score a non-learned controller with the evaluation of the learned policies.

``python -m covrl.baselines.run baseline=greedy env.n_agents=6`` writes ``results.json``
(everything :func:`covrl.evaluate.evaluate` returns, plus ``method``, ``config`` and
``wall_seconds``) into the Hydra run dir, and does nothing if it is already there, so an
interrupted multirun can simply be started again. The twelve paper configurations for all
three baselines::

    python -m covrl.baselines.run -m baseline=random,lawnmower,greedy env.n_agents=2,4,6 \\
        env.sensing_radius=5,7 env.comm_range=5,15
"""

from __future__ import annotations

import time
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from covrl import config as config_module
from covrl.atomic import write_json_atomic
from covrl.baselines import BASELINES
from covrl.config import env_kwargs
from covrl.envs import CoverageEnv
from covrl.evaluate import CONF_DIR, evaluate, table1_row


def make_baseline(cfg: DictConfig, device: str = "cpu"):
    """The controller ``cfg.baseline`` names, built for the env ``cfg.env`` describes."""
    params = OmegaConf.to_container(cfg.baseline, resolve=True)
    name = params.pop("name")
    if name not in BASELINES:
        raise ValueError(f"baseline.name={name!r} is not allowed: baseline.name must be one "
                         f"of {tuple(BASELINES)}")
    probe = CoverageEnv(num_envs=1, device=device, **env_kwargs(cfg.env))
    return BASELINES[name](probe, **params)


def run(cfg: DictConfig, run_dir: Path) -> dict | None:
    """Evaluate the baseline into ``run_dir / "results.json"``; ``None`` if it exists."""
    path = run_dir / "results.json"
    if path.exists():
        print(f"skip: {path} exists")
        return None
    started = time.perf_counter()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    policy = make_baseline(cfg, cfg.device)
    result = evaluate(policy, cfg.env, cfg.eval, cfg.device, run_dir)
    result.update(method=cfg.baseline.name, config=OmegaConf.to_container(cfg, resolve=True),
                  wall_seconds=time.perf_counter() - started)
    write_json_atomic(path, result)
    print(f"{cfg.baseline.name} N={cfg.env.n_agents} sigma={cfg.env.sensing_radius} "
          f"R={cfg.env.comm_range}: {table1_row(result)}")
    return result


config_module.register()


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="baseline")
def main(cfg: DictConfig) -> None:
    run(cfg, Path(HydraConfig.get().runtime.output_dir))


if __name__ == "__main__":
    main()
