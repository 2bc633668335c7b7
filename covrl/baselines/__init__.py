"""Non-learned controllers, scored by :func:`covrl.evaluation.rollout.evaluate` like the
policies, registered by name where each is defined: ``baseline=<name>``.

Each is a ``TensorDictModuleBase`` built from the env, ``BASELINES[name].build(env,
**params)``, that reads the env's tensordict and writes ``("agents", "action") [B, N]``, every
env of the batch at once. A new baseline is one module in this package that registers its
class with :func:`baseline` (and the dataclass that types its parameters), plus
``covrl/conf/baseline/<name>.yaml``; the package imports every module in it, so nothing else
lists the names (``docs/extending.md``).
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass

from omegaconf import MISSING


@dataclass
class BaselineConfig:
    """What every baseline's config holds; one with parameters registers a subclass."""

    name: str = MISSING


@dataclass(frozen=True)
class Baseline:
    build: type
    schema: type = BaselineConfig


BASELINES: dict[str, Baseline] = {}


def baseline(name: str, schema: type = BaselineConfig):
    """Register the decorated controller class as ``baseline=<name>``, its parameters typed
    by ``schema``."""
    def register(cls: type) -> type:
        BASELINES[name] = Baseline(cls, schema)
        return cls
    return register


for _module in pkgutil.iter_modules(__path__):
    importlib.import_module(f"{__name__}.{_module.name}")
