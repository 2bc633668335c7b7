"""Shared tiny configurations for the baseline tests."""

import pytest
from omegaconf import OmegaConf

from covrl.config import EnvConfig, EvalConfig

TINY_ENV = dict(n_agents=3, grid_size=[6, 6], sensing_radius=1.5, comm_range=2.0, max_steps=10)


@pytest.fixture
def tiny_cfgs():
    """``(env_cfg, eval_cfg)`` for a 10-step, two-episode evaluation on a 6 x 6 grid."""
    return (OmegaConf.structured(EnvConfig(**TINY_ENV)),
            OmegaConf.structured(EvalConfig(episodes=2, gif=False)))
