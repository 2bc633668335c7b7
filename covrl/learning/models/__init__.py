"""The networks an actor or a critic is made of, registered by name: ``model=<name>``.

A model is one module in this package that registers a builder with :func:`model`, plus
``covrl/conf/model/<name>.yaml``; the package imports every module in it, so nothing else
lists the names. A builder takes ``(env, model_cfg, in_keys, n_outputs, centralized,
device)`` and returns an ``nn.Module`` that maps the tensors of ``in_keys`` (``[..., N, ...]``
each) to ``[..., N, n_outputs]``; ``centralized``: each agent's output reads every agent's
inputs (MAPPO's critic). ``docs/extending.md`` walks through adding one.
"""

from __future__ import annotations

from dataclasses import dataclass

from omegaconf import MISSING

from covrl.registry import Registry, import_all


@dataclass
class ModelConfig:
    """What every model reads; a model with more parameters registers a subclass."""

    name: str = MISSING
    inputs: list[str] = MISSING     # keys under "agents", each flattened per agent
    num_cells: list[int] = MISSING
    activation: str = MISSING
    share_params: bool = MISSING
    prior: str | None = MISSING     # a residual policy on this baseline's moves (policy.py)
    prior_logit: float = MISSING
    no_reversal: bool = MISSING
    critic_state: bool = MISSING    # MAPPO's critic on the env's global state (algorithms.py)


MODELS = Registry("model", ModelConfig)
model = MODELS.register


def inputs_of(env, model_cfg) -> tuple[list, list[int], int]:
    """The keys of ``model.inputs`` under ``"agents"``, their numbers of trailing dims after
    ``[B, N]``, and the number of features ``F`` they flatten to."""
    specs = env.observation_spec["agents"]
    missing = [k for k in model_cfg.inputs if k not in specs.keys()]
    if missing:
        raise ValueError(f"model.inputs={list(model_cfg.inputs)} is not allowed: the env "
                         f"outputs no {missing} (local_view needs env.view_radius > 0, "
                         f"coarse_view env.coarse_size > 0)")
    shapes = [specs[k].shape[2:] for k in model_cfg.inputs]
    return ([("agents", k) for k in model_cfg.inputs], [len(s) for s in shapes],
            sum(s.numel() for s in shapes))


def network(env, model_cfg, n_outputs: int, centralized: bool, device):
    """The registered model ``model_cfg.name`` on the inputs of ``model.inputs``."""
    if model_cfg.name not in MODELS:
        raise ValueError(f"model.name={model_cfg.name!r} is not allowed: model.name must be "
                         f"one of {sorted(MODELS)}")
    in_keys = inputs_of(env, model_cfg)[0]
    return MODELS[model_cfg.name].build(env, model_cfg, in_keys, n_outputs, centralized,
                                        device)


import_all(__name__, __path__)
