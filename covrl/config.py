"""Structured configs: every hyperparameter, typed, registered in Hydra's ConfigStore so that
a misspelt key or a wrong type fails before anything runs. The YAML files in ``conf/`` pick
values; these dataclasses say what may be picked."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, OmegaConf


@dataclass
class EnvConfig:
    """The arguments of :class:`covrl.envs.CoverageEnv` (default: the paper preset)."""

    n_agents: int = 4
    grid_size: list[int] = field(default_factory=lambda: [30, 30])
    cell_size: float = 1.0
    sensing_radius: float = 5.0
    comm_range: float = 15.0
    alpha: float = 0.1
    beta: float = 1.0
    zeta0: float = 0.01
    max_steps: int = 500
    collision_resolution: bool = True
    collision_distance: float | None = None
    init: str = "connected"
    consensus: str = "neighbors"
    h_A: float = 2.0
    h_E: float = 10.0
    h_T: int = 50
    h_C: float = 0.5
    h_D: float = 20.0
    h_B: float = 1.0
    h_S: float = 20.0
    compile: bool = False


@dataclass
class AlgoConfig:
    """IPPO and MAPPO differ only in what the critic sees."""

    name: str = "ippo"
    centralised_critic: bool = False


@dataclass
class ModelConfig:
    name: str = "mlp"
    num_cells: list[int] = field(default_factory=lambda: [256, 256])
    activation: str = "relu"
    share_params: bool = False


@dataclass
class TrainConfig:
    episodes: int = 500
    num_envs: int = 10
    lr: float = 1e-3
    seed: int = 0
    device: str = "cpu"
    gamma: float = 0.99
    lmbda: float = 0.95
    clip_epsilon: float = 0.2
    entropy_coef: float = 0.01
    critic_coef: float = 1.0
    epochs: int = 4
    minibatch_size: int = 1000
    max_grad_norm: float = 1.0
    reward_scale: float = 0.01
    value_norm: bool = True
    checkpoint_every: int = 5
    resume: str | None = None
    threads: int | None = None


@dataclass
class LoggerConfig:
    backend: str = "tensorboard"


@dataclass
class EvalConfig:
    episodes: int = 10
    seed: int = 1000
    sample: bool = False
    collision_resolution: bool = False
    gif: bool = True


@dataclass
class Config:
    env: EnvConfig = MISSING
    algo: AlgoConfig = MISSING
    model: ModelConfig = MISSING
    train: TrainConfig = MISSING
    logger: LoggerConfig = MISSING
    eval: EvalConfig = MISSING


@dataclass
class EvaluateConfig:
    """``covrl-evaluate checkpoint=<path>``: re-score a saved policy."""

    checkpoint: str = MISSING
    eval: EvalConfig = MISSING
    output: str | None = None


@dataclass
class RandomBaselineConfig:
    """Uniform actions from the baseline's own generator."""

    name: str = "random"
    seed: int = 0


@dataclass
class LawnmowerBaselineConfig:
    """A fixed closed sweep of the agent's own strip of columns; no parameters."""

    name: str = "lawnmower"


@dataclass
class GreedyBaselineConfig:
    """Head for the largest awareness deficit, discounted by ``gamma ** distance``."""

    name: str = "greedy"
    gamma: float = 0.7


@dataclass
class BaselineRunConfig:
    """``python -m covrl.baselines.run baseline=<name>``: score a non-learned controller."""

    baseline: Any = MISSING
    env: EnvConfig = MISSING
    eval: EvalConfig = MISSING
    device: str = "cpu"
    threads: int | None = None


ALGOS = ("ippo", "mappo")
ACTIVATIONS = ("relu", "tanh")
LOGGERS = ("tensorboard", "csv")


def register() -> None:
    """Register the schemas; the YAML files in ``conf/`` extend them by name."""
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=Config)
    cs.store(name="evaluate_schema", node=EvaluateConfig)
    cs.store(name="baseline_run_schema", node=BaselineRunConfig)
    for name, node in (("random", RandomBaselineConfig), ("lawnmower", LawnmowerBaselineConfig),
                       ("greedy", GreedyBaselineConfig)):
        cs.store(group="baseline", name=f"{name}_schema", node=node)
    for group, node in (("env", EnvConfig), ("algo", AlgoConfig), ("model", ModelConfig),
                        ("train", TrainConfig), ("logger", LoggerConfig), ("eval", EvalConfig)):
        cs.store(group=group, name=f"{group}_schema", node=node)


def env_kwargs(env_cfg) -> dict:
    """``CoverageEnv`` keyword arguments from an ``env`` config node."""
    kwargs = OmegaConf.to_container(env_cfg, resolve=True) if OmegaConf.is_config(env_cfg) \
        else dict(env_cfg)
    return {**kwargs, "grid_size": tuple(kwargs["grid_size"])}


def _require(ok: bool, key: str, value, allowed: str) -> None:
    if not ok:
        raise ValueError(f"config {key}={value!r} is not allowed: {key} must be {allowed}")


def validate(cfg) -> None:
    """Ranges the types cannot say; the env checks its own arguments when it is built."""
    t = cfg.train
    _require(cfg.algo.name in ALGOS, "algo.name", cfg.algo.name, f"one of {ALGOS}")
    _require(cfg.model.activation in ACTIVATIONS, "model.activation", cfg.model.activation,
             f"one of {ACTIVATIONS}")
    _require(len(cfg.model.num_cells) >= 1 and min(cfg.model.num_cells) >= 1,
             "model.num_cells", list(cfg.model.num_cells), "a non-empty list of sizes >= 1")
    _require(cfg.logger.backend in LOGGERS, "logger.backend", cfg.logger.backend,
             f"one of {LOGGERS}")
    _require(len(cfg.env.grid_size) == 2, "env.grid_size", list(cfg.env.grid_size), "[W, H]")
    for key in ("episodes", "num_envs", "epochs", "minibatch_size", "checkpoint_every"):
        _require(t[key] >= 1, f"train.{key}", t[key], ">= 1")
    for key in ("lr", "max_grad_norm", "reward_scale"):
        _require(t[key] > 0, f"train.{key}", t[key], "> 0")
    for key in ("gamma", "lmbda"):
        _require(0 <= t[key] <= 1, f"train.{key}", t[key], "in [0, 1]")
    _require(t.clip_epsilon > 0, "train.clip_epsilon", t.clip_epsilon, "> 0")
    _require(t.entropy_coef >= 0, "train.entropy_coef", t.entropy_coef, ">= 0")
    _require(cfg.eval.episodes >= 1, "eval.episodes", cfg.eval.episodes, ">= 1")
