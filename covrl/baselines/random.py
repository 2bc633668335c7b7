"""Uniform random actions: the floor every controller should beat."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from omegaconf import MISSING
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from covrl.baselines import BaselineConfig, baseline
from covrl.envs import CoverageEnv


@dataclass
class RandomConfig(BaselineConfig):
    seed: int = MISSING  # of the controller's own generator


@baseline("random", RandomConfig)

class RandomBaseline(TensorDictModuleBase):
    """Each agent picks north, south, east, west or hold uniformly at random.

    The draws come from the controller's own ``torch.Generator`` seeded with ``seed``, so an
    evaluation reproduces exactly and does not disturb torch's global generator.
    Reads ``("agents", "position") [B, N, 2]`` (for the batch shape only); writes
    ``("agents", "action") [B, N]`` int64 in 0..4.
    """

    def __init__(self, env: CoverageEnv, seed: int = 0):
        super().__init__()
        self.in_keys = [("agents", "position")]
        self.out_keys = [("agents", "action")]
        self.device = torch.device(env.device)
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(int(seed))

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        shape = td.get(("agents", "position")).shape[:-1]
        action = torch.randint(5, shape, generator=self.generator, device=self.device)
        return td.set(("agents", "action"), action)
