"""The reward terms of eq. (8), one function each, registered by name where defined.

Each term maps the parameters and what the step measured (:class:`Signals`) to ``[B, N]``;
the reward (8f) is their sum, and each term is also reported on its own (the env's
``("agents", "info", <name>)`` and the training log's ``reward_terms/<name>``). A new term is
one function here under :func:`term`, its weight as a field of
:class:`~covrl.envs.params.CoverageParams` and that weight's value in
``covrl/conf/env/paper.yaml`` (``docs/extending.md``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import torch

from covrl.envs.params import CoverageParams


class Signals(NamedTuple):
    """What the step measured that the terms read, each ``[B, N]`` unless said.

    gain: the change of the own map's summed Z (8a); explored: the number of cells (8b) pays
    for; level: the own map's mean Z (``reward="awareness"``, what Table I's mean awareness
    averages over the steps); connected [B]: the working agents form one component;
    out_of_bounds, collided: the flags of (8d), (8e); position [B, N, 2]; working [B, N] or
    None (every agent works). ``gain`` and ``explored`` are 0 under ``reward="awareness"``,
    ``level`` under ``reward="paper"``.
    """

    gain: torch.Tensor
    explored: torch.Tensor
    level: torch.Tensor
    connected: torch.Tensor
    out_of_bounds: torch.Tensor
    collided: torch.Tensor
    position: torch.Tensor
    working: torch.Tensor | None


Term = Callable[[CoverageParams, Signals], torch.Tensor]
TERMS: dict[str, Term] = {}


def term(fn: Term) -> Term:
    """Register ``fn`` as the reward term named after it."""
    TERMS[fn.__name__] = fn
    return fn


@term
def awareness_gain(p: CoverageParams, s: Signals) -> torch.Tensor:
    return p.h_A * s.gain  # (8a)


@term
def exploration(p: CoverageParams, s: Signals) -> torch.Tensor:
    return p.h_E * s.explored  # (8b)


@term
def connectivity(p: CoverageParams, s: Signals) -> torch.Tensor:
    return torch.where(s.connected, p.h_C, -p.h_D).unsqueeze(-1).expand_as(s.gain)  # (8c)


@term
def boundary(p: CoverageParams, s: Signals) -> torch.Tensor:
    return -p.h_B * s.out_of_bounds.float()  # (8d)


@term
def collision(p: CoverageParams, s: Signals) -> torch.Tensor:
    return -p.h_S * s.collided.float()  # (8e)


@term
def awareness(p: CoverageParams, s: Signals) -> torch.Tensor:
    return p.h_Z * s.level  # reward="awareness": the level of Z in place of (8a), (8b)


REWARD_TERMS = tuple(TERMS)


def reward_terms(p: CoverageParams, s: Signals) -> dict[str, torch.Tensor]:
    """Every registered term ``[B, N]``; (8f) is their sum. A failed agent gets 0."""
    terms = {name: fn(p, s) for name, fn in TERMS.items()}
    if s.working is None:
        return terms
    return {k: torch.where(s.working, v, 0.0) for k, v in terms.items()}
