"""The one tiny preset of the tests, and composing configs from the packaged ``covrl/conf``."""

import pytest
from omegaconf import OmegaConf

from covrl.config import compose_config

# A 6 x 6 grid, 3 agents, 12-step episodes: every app runs in about a second.
TINY_ENV = ("env.grid_size=[6,6]", "env.max_steps=12", "env.sensing_radius=1.5",
            "env.comm_range=2", "env.n_agents=3", "eval.episodes=2", "eval.gif=false",
            "env.compile=false")  # the compiled step has its own tests
TINY_TRAIN = ("train.episodes=8", "train.num_envs=4", "train.minibatch_size=24",
              "train.epochs=2", "model.num_cells=[16,16]", "train.checkpoint_every=1")
TINY = {"config": TINY_ENV + TINY_TRAIN, "baseline": TINY_ENV}


@pytest.fixture
def cfg_of():
    """``cfg_of(*overrides, name="config")``: a composed app config, paper defaults."""
    return lambda *overrides, name="config", **kw: compose_config(name, overrides, **kw)


@pytest.fixture
def tiny_overrides():
    """``tiny_overrides(name="config")``: the tiny preset's overrides of an app, a list."""
    return lambda name="config": list(TINY[name])


@pytest.fixture
def tiny_cfg():
    """``tiny_cfg(*overrides, name="config")``: the tiny preset, then ``overrides``."""
    return lambda *overrides, name="config", **kw: compose_config(
        name, [*TINY[name], *overrides], **kw)


@pytest.fixture
def tiny_cfgs(tiny_cfg):
    """``(env_cfg, eval_cfg)`` of the tiny preset, for scoring a controller directly."""
    cfg = tiny_cfg(name="baseline")
    return OmegaConf.create(cfg.env), OmegaConf.create(cfg.eval)
