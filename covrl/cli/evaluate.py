"""``covrl-evaluate checkpoint=<path>``: re-score a saved policy without retraining.

``covrl-evaluate checkpoint=<path> env.n_agents=6`` runs it with other env values (a policy
with shared parameters trained on N agents, run on M); ``eval.failures=2`` makes two agents
of each episode fail at ``eval.failure_step``. Writes ``evaluation.json`` beside the run
(``output=<folder>`` elsewhere). ``checkpoint=pretrained`` scores the policy shipped in the
package (:mod:`covrl.learning.pretrained`), writing into the Hydra run directory.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from covrl import config as config_module
from covrl.atomic import write_json_atomic
from covrl.cli.errors import readable_errors
from covrl.config import CONF_DIR, validate_run
from covrl.evaluation.rollout import evaluate
from covrl.learning.checkpoint import PRETRAINED_NAME, load_checkpoint, policy_from_checkpoint
from covrl.runs import start, table1_row

config_module.register()


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="evaluate")
@readable_errors("covrl-evaluate")
def main(cfg: DictConfig) -> None:
    validate_run(cfg)
    start(cfg)
    overrides = {k: v for k, v in OmegaConf.to_container(cfg.env).items() if v is not None}
    saved = load_checkpoint(cfg.checkpoint)
    policy, run_cfg = policy_from_checkpoint(saved, cfg.device, overrides)
    if cfg.output:
        out = Path(cfg.output)
    elif cfg.checkpoint == PRETRAINED_NAME:  # not into the installed package
        out = Path(HydraConfig.get().runtime.output_dir)
    else:
        out = Path(cfg.checkpoint).resolve().parent.parent
    result = evaluate(policy, run_cfg.env, cfg.eval, cfg.device, out)
    result.update(checkpoint=str(cfg.checkpoint), env_overrides=overrides,
                  eval=OmegaConf.to_container(cfg.eval),
                  trained_env=saved["config"]["env"],
                  recipe=run_cfg.recipe, config=OmegaConf.to_container(run_cfg))
    write_json_atomic(out / "evaluation.json", result)
    print(table1_row(result))
    print(f"wrote {out / 'evaluation.json'}")


if __name__ == "__main__":
    main()
