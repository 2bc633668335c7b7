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

from dataclasses import dataclass

from omegaconf import MISSING

from covrl.registry import Registry, import_all


@dataclass
class BaselineConfig:
    """What every baseline's config holds; one with parameters registers a subclass."""

    name: str = MISSING


BASELINES = Registry("baseline", BaselineConfig)
baseline = BASELINES.register

import_all(__name__, __path__)
