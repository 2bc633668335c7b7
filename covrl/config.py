"""Structured configs: every hyperparameter, typed, registered in Hydra's ConfigStore so that
a misspelt key or a wrong type fails before anything runs.

The YAML files in ``covrl/conf/`` (shipped inside the package) are the one place the values
live; these dataclasses only say what may be picked, so their fields carry no defaults. The
env schema is derived from :class:`covrl.envs.params.CoverageParams`, the one list of the
model's parameters.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from covrl.baselines import BASELINES
from covrl.baselines.teacher import STUDENT
from covrl.envs.params import CoverageParams
from covrl.learning.algorithms import ALGOS, critic_reads_state
from covrl.learning.collectors import BACKENDS
from covrl.learning.imitation import placement
from covrl.learning.models import MODELS, ModelConfig
from covrl.learning.models.mlp import ACTIVATIONS

CONF_DIR = str(Path(__file__).resolve().parent / "conf")


def _schema_type(name: str, hint):
    """The Hydra type of a ``CoverageParams`` field: ``grid_size`` is a ``[W, H]`` list, and a
    number-or-one-per-agent (``float | tuple``, a union OmegaConf cannot type) is ``Any``,
    checked by ``CoverageParams``."""
    if name == "grid_size":
        return list[int]
    if any(typing.get_origin(arg) is tuple for arg in typing.get_args(hint)):
        return Any
    return hint


def _env_schema() -> type:
    """``CoverageParams``'s constructor arguments as a Hydra schema (a ``grid_size`` tuple
    becomes a ``[W, H]`` list), plus ``compile`` (``auto``, ``true`` or ``false``, checked by
    ``CoverageEnv``)."""
    hints = typing.get_type_hints(CoverageParams)
    fields = [(f.name, _schema_type(f.name, hints[f.name]), MISSING)
              for f in dataclasses.fields(CoverageParams) if f.init]
    return dataclasses.make_dataclass("EnvConfig", [*fields, ("compile", Any, MISSING)])


EnvConfig = _env_schema()


def _env_overrides_schema() -> type:
    """The same fields, each ``None`` unless given: what ``covrl-evaluate`` changes of a
    checkpoint's env (``env.n_agents=6``); a misspelt key still fails."""
    fields = [(f.name, f.type | None, dataclasses.field(default=None))
              for f in dataclasses.fields(EnvConfig)]
    return dataclasses.make_dataclass("EnvOverrides", fields)


EnvOverrides = _env_overrides_schema()


@dataclass
class AlgoConfig:
    """IPPO and MAPPO differ only in what the critic sees."""

    name: str = MISSING
    centralised_critic: bool = MISSING


@dataclass
class TrainConfig:
    episodes: int = MISSING
    num_envs: int = MISSING
    collectors: int = MISSING
    collector_backend: str = MISSING
    lr: float = MISSING
    seed: int = MISSING
    seeds: list[int] = MISSING
    gamma: float = MISSING
    lmbda: float = MISSING
    clip_epsilon: float = MISSING
    entropy_coef: float = MISSING
    critic_coef: float = MISSING
    epochs: int = MISSING
    minibatch_size: int = MISSING
    max_grad_norm: float = MISSING
    reward_scale: float = MISSING
    value_norm: bool = MISSING
    select_every: int = MISSING
    select_episodes: int = MISSING
    select_seed: int = MISSING
    checkpoint_every: int = MISSING
    resume: str | None = MISSING
    critic_only_iterations: int = MISSING
    dagger_iterations: int = MISSING
    dagger_beta: float = MISSING
    dagger_epochs: int = MISSING
    dagger_label_every: int = MISSING
    dagger_temperature: float = MISSING
    dagger_data: list[str] = MISSING
    configs: list[Any] = MISSING
    ppo_configs: list[Any] = MISSING
    mixed_configs: bool = MISSING
    dagger_symmetries: bool = MISSING
    teacher: str = MISSING
    teacher_horizon: int = MISSING
    teacher_bases: list[str] = MISSING
    teacher_momentum: float = MISSING


@dataclass
class LoggerConfig:
    backend: str = MISSING


@dataclass
class EvalConfig:
    episodes: int = MISSING
    seed: int = MISSING
    sample: bool = MISSING
    collision_resolution: bool = MISSING
    gif: bool = MISSING
    failures: int = MISSING
    failure_step: int = MISSING


@dataclass
class RunConfig:
    """What every entry point takes: where tensors live and how many threads torch uses."""

    device: str = "cpu"             # cpu | cuda | cuda:0 ...
    threads: int | None = None      # torch intra-op threads; None: torch's default


@dataclass
class Config(RunConfig):
    """``covrl-train``."""

    env: EnvConfig = MISSING
    algo: AlgoConfig = MISSING
    model: ModelConfig = MISSING
    train: TrainConfig = MISSING
    logger: LoggerConfig = MISSING
    eval: EvalConfig = MISSING
    recipe: str = MISSING           # the frozen name of the recipe group's choice
    recipe_algo: str | None = None  # the only algorithm the recipe works with; None: either


@dataclass
class EvaluateConfig(RunConfig):
    """``covrl-evaluate checkpoint=<path>``: re-score a saved policy."""

    checkpoint: str = MISSING
    eval: EvalConfig = MISSING
    output: str | None = MISSING
    env: EnvOverrides = dataclasses.field(default_factory=EnvOverrides)


@dataclass
class BaselineRunConfig(RunConfig):
    """``covrl-baseline baseline=<name>``: score a non-learned controller."""

    baseline: Any = MISSING
    env: EnvConfig = MISSING
    eval: EvalConfig = MISSING


LOGGERS = ("tensorboard", "csv")


def register() -> None:
    """Register the schemas; the YAML files in ``covrl/conf/`` extend them by name."""
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=Config)
    cs.store(name="evaluate_schema", node=EvaluateConfig)
    cs.store(name="baseline_run_schema", node=BaselineRunConfig)
    for name, entry in BASELINES.items():  # each baseline's YAML extends <name>_schema
        cs.store(group="baseline", name=f"{name}_schema", node=entry.schema)
    for name, entry in MODELS.items():  # and each model's
        cs.store(group="model", name=f"{name}_schema", node=entry.schema)
    for group, node in (("env", EnvConfig), ("algo", AlgoConfig), ("train", TrainConfig),
                        ("logger", LoggerConfig), ("eval", EvalConfig)):
        cs.store(group=group, name=f"{group}_schema", node=node)


def compose_config(name: str = "config", overrides=(), return_hydra_config: bool = False
                   ) -> DictConfig:
    """Compose ``covrl/conf/<name>.yaml`` with ``overrides`` outside a Hydra app (tests,
    benchmarks, notebooks)."""
    register()
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        return compose(name, overrides=list(overrides), return_hydra_config=return_hydra_config)


def _require(ok: bool, key: str, value, allowed: str) -> None:
    if not ok:
        raise ValueError(f"config {key}={value!r} is not allowed: {key} must be {allowed}")


# what one of train.configs may set: the task, not the observations the model reads
CONFIG_KEYS = ("n_agents", "sensing_radius", "comm_range", "grid_size", "obstacles",
               "failure_prob")


def are_overrides(entries) -> bool:
    """Whether each of ``entries`` (``train.configs``, ``train.ppo_configs``) is an env
    override of the task's keys only."""
    return all(isinstance(c, dict | DictConfig) and set(c) <= set(CONFIG_KEYS) for c in entries)


def validate(cfg) -> None:
    """Ranges the types cannot say; the env checks its own arguments when it is built."""
    t = cfg.train
    _require(cfg.algo.name in ALGOS, "algo.name", cfg.algo.name, f"one of {tuple(ALGOS)}")
    _require(cfg.algo.centralised_critic == ALGOS[cfg.algo.name], "algo.centralised_critic",
             cfg.algo.centralised_critic,
             f"{ALGOS[cfg.algo.name]} for algo.name={cfg.algo.name!r} (pick the algorithm "
             f"with algo=ippo or algo=mappo)")
    _require(cfg.recipe_algo in (None, cfg.algo.name), "algo", cfg.algo.name,
             f"{cfg.recipe_algo!r} under recipe={cfg.recipe} (the recipe pins its algorithm; "
             f"drop the algo override)")
    _require(cfg.model.name in MODELS, "model.name", cfg.model.name, f"one of {sorted(MODELS)}")
    _require(cfg.model.activation in ACTIVATIONS, "model.activation", cfg.model.activation,
             f"one of {tuple(ACTIVATIONS)}")
    _require(len(cfg.model.num_cells) >= 1 and min(cfg.model.num_cells) >= 1,
             "model.num_cells", list(cfg.model.num_cells), "a non-empty list of sizes >= 1")
    _require(cfg.logger.backend in LOGGERS, "logger.backend", cfg.logger.backend,
             f"one of {LOGGERS}")
    _require(len(cfg.env.grid_size) == 2, "env.grid_size", list(cfg.env.grid_size), "[W, H]")
    _require(len(cfg.model.inputs) >= 1, "model.inputs", list(cfg.model.inputs),
             "a non-empty list of the env's agent keys")
    _require(cfg.model.prior is None or cfg.model.prior in BASELINES, "model.prior",
             cfg.model.prior, f"null or one of {sorted(BASELINES)}")
    for key in ("num_envs", "epochs", "minibatch_size", "checkpoint_every", "dagger_epochs",
                "dagger_label_every", "teacher_horizon"):
        _require(t[key] >= 1, f"train.{key}", t[key], ">= 1")
    _require(t.episodes >= (0 if t.dagger_iterations else 1), "train.episodes", t.episodes,
             ">= 1 (>= 0 with train.dagger_iterations: DAgger alone)")
    _require(0 <= t.dagger_beta <= 1, "train.dagger_beta", t.dagger_beta, "in [0, 1]")
    _require(t.teacher_momentum >= 0 and (t.teacher_momentum == 0 or cfg.env.last_move),
             "train.teacher_momentum", t.teacher_momentum,
             ">= 0, and > 0 only with env.last_move=true")
    _require(t.dagger_temperature >= 0, "train.dagger_temperature", t.dagger_temperature,
             ">= 0 (0: the teacher's move)")
    _require(all((Path(folder) / "round_0.pt").exists() for folder in t.dagger_data),
             "train.dagger_data", list(t.dagger_data), "a list of runs' dagger/ folders (each "
             "with round_0.pt), [] for none")
    _require(are_overrides(t.configs), "train.configs", OmegaConf.to_container(t.configs),
             f"a list of env overrides, each of the keys {list(CONFIG_KEYS)}")
    _require(are_overrides(t.ppo_configs) and (not t.ppo_configs or (t.configs and t.episodes)),
             "train.ppo_configs", OmegaConf.to_container(t.ppo_configs),
             f"[], or with train.configs and PPO (train.episodes > 0) a list of env overrides, "
             f"each of the keys {list(CONFIG_KEYS)}")
    tasks = len(t.configs) + len(t.ppo_configs)  # the configurations PPO collects in
    _require(not t.mixed_configs or (t.configs and t.num_envs % tasks == 0
                                     and t.minibatch_size >= tasks),
             "train.mixed_configs", t.mixed_configs, f"false, or true with train.configs, "
             f"train.num_envs={t.num_envs} a multiple of their number (train.ppo_configs "
             f"counted) and "
             f"train.minibatch_size={t.minibatch_size} at least it (each iteration collects "
             f"num_envs / K episodes in each of the K configurations, each step minibatch_size"
             f" / K frames of each)")
    _require(not (t.seeds and t.configs), "train.seeds", list(t.seeds),
             "[] with train.configs (the seeds' stacked networks keep the run's own env's "
             "constants in every configuration)")
    _require(not t.configs or cfg.model.name == "gnn", "train.configs",
             OmegaConf.to_container(t.configs), "[] unless model=gnn (weights that fit every "
             "N and grid)")
    _require(not t.configs or not t.episodes or (
        t.collectors == 1 and not critic_reads_state(cfg.model, cfg.algo)), "train.configs",
        OmegaConf.to_container(t.configs), f"[] for PPO (train.episodes={t.episodes}) with "
        f"train.collectors={t.collectors} or model.critic_state=true (PPO over several "
        f"configurations collects in this process, and its critic reads what every N has)")
    _, problems = placement(cfg)
    _require(not problems, "train.dagger_data", list(t.dagger_data), f"runs' rounds that "
             f"this run's teacher labelled, driven as this run would, in one of its envs: "
             f"{'; '.join(problems)}")
    bases = sorted(set(BASELINES) - {"teacher"})
    _require(t.teacher == "rollout" or t.teacher in bases, "train.teacher", t.teacher,
             f"rollout (the centralised rollout teacher) or one of {bases}")
    _require(len(t.teacher_bases) >= 1 and set(t.teacher_bases) <= {*bases, STUDENT},
             "train.teacher_bases", list(t.teacher_bases),
             f"a non-empty list of {bases} and {STUDENT!r} (the student as it acts)")
    _require(STUDENT not in t.teacher_bases or not t.dagger_data, "train.dagger_data",
             list(t.dagger_data), f"[] with {STUDENT!r} among train.teacher_bases (another "
             f"run's rounds were labelled by improving on another student)")
    for key in ("critic_coef", "critic_only_iterations", "dagger_iterations"):
        _require(t[key] >= 0, f"train.{key}", t[key], ">= 0")
    _require(t.collectors >= 1 and t.num_envs % t.collectors == 0, "train.collectors",
             t.collectors, f">= 1 and a divisor of train.num_envs={t.num_envs} (each worker "
             f"steps num_envs / collectors envs)")
    _require(t.collector_backend in BACKENDS, "train.collector_backend", t.collector_backend,
             f"one of {BACKENDS}")
    _require(t.collectors == 1 or t.collector_backend != "ray"
             or importlib.util.find_spec("ray") is not None, "train.collector_backend",
             t.collector_backend, "process, or ray with ray installed (pip install "
             "'covrl[ray]')")
    _require(len(set(t.seeds)) == len(t.seeds) and all(s >= 0 for s in t.seeds),
             "train.seeds", list(t.seeds), "[] (one run, of train.seed) or distinct seeds >= 0")
    _require(not t.seeds or (t.dagger_iterations == 0 and t.collectors == 1), "train.seeds",
             list(t.seeds), f"[] with train.dagger_iterations={t.dagger_iterations} or "
             f"train.collectors={t.collectors} (seeds side by side train PPO in this process)")
    _require(t.episodes % t.num_envs == 0, "train.episodes", t.episodes,
             f"a multiple of train.num_envs={t.num_envs} (one iteration is one episode in "
             f"each env)")
    for key in ("lr", "max_grad_norm", "reward_scale"):
        _require(t[key] > 0, f"train.{key}", t[key], "> 0")
    _require(t.select_every >= 0, "train.select_every", t.select_every,
             ">= 0 (0: no selection)")
    _require(t.select_episodes >= 1, "train.select_episodes", t.select_episodes, ">= 1")
    _require(not t.select_every or t.select_seed != cfg.eval.seed, "train.select_seed",
             t.select_seed, f"other than eval.seed={cfg.eval.seed} (a policy is not picked "
             f"on the start states it is scored on)")
    for key in ("gamma", "lmbda"):
        _require(0 <= t[key] <= 1, f"train.{key}", t[key], "in [0, 1]")
    _require(t.clip_epsilon > 0, "train.clip_epsilon", t.clip_epsilon, "> 0")
    _require(t.entropy_coef >= 0, "train.entropy_coef", t.entropy_coef, ">= 0")
    _require(not cfg.model.no_reversal or cfg.env.last_move, "model.no_reversal",
             cfg.model.no_reversal, "false without env.last_move=true (the rule reads each "
             "agent's previous move)")
    validate_run(cfg)


def validate_run(cfg) -> None:
    """What every entry point's config must hold (training, evaluation, baselines), checked
    before anything runs."""
    _require(cfg.eval.episodes >= 1, "eval.episodes", cfg.eval.episodes, ">= 1")
    _require(cfg.threads is None or cfg.threads >= 1, "threads", cfg.threads, "null or >= 1")
