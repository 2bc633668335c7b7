"""``covrl-train``: train a team with PPO (IPPO or MAPPO), then evaluate it (Table I metrics).

``covrl-train recipe=covrl env.n_agents=6`` writes ``results.json``, ``checkpoints/last.pt``
and the logs into the Hydra run dir; ``covrl-train --cfg job`` prints the composed config.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from covrl import config as config_module
from covrl.cli.errors import readable_errors
from covrl.config import CONF_DIR, validate
from covrl.learning.loop import train
from covrl.runs import start

config_module.register()


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="config")
@readable_errors("covrl-train")
def main(cfg: DictConfig) -> float:
    """Returns the run's mean awareness: the objective of ``experiment=tune``."""
    validate(cfg)
    start(cfg)
    return train(cfg, Path(HydraConfig.get().runtime.output_dir))["mean_awareness"]


if __name__ == "__main__":
    main()
