"""Seeds trained side by side in one process (``train.seeds=[0, 1, 2]``): S independent runs
that share one env batch, one network call and one optimiser step, and nothing else.

Each seed's actor and critic are built as its own single-seed run builds them (after
``torch.manual_seed(seed)``), then stacked: :class:`Seeds` holds the S copies of a network
with every parameter stacked ``[S, ...]`` and runs copy ``s`` on part ``s`` of its inputs
(their leading dim split into S equal parts, seed-major, with ``torch.vmap``), as TorchRL's
``MultiAgentMLP`` runs one network per agent; networks made of
:class:`~covrl.learning.models.mlp.AgentMLP` layers stack in those layers' own batched
matmuls instead (weights ``[S * groups, ...]``, seed-major). The env steps
``S * num_envs`` envs, seed ``s`` owning envs ``[s * num_envs, (s + 1) * num_envs)``. The
update draws each seed's minibatches from the seed's own frames with its own generator and
feeds the loss ``[S, minibatch]`` batches, so that everything a PPO update reduces over
stays within a seed: the advantage's normalisation (per seed and agent), PopArt's
statistics (:class:`SeedsPopArt`), each loss term's mean, the gradient's norm and its
clipping (:func:`clip_grad_norm`, each parameter's leading dim split into S); Adam's update
is elementwise, so one Adam over the stacked parameters is S Adams. A seed's update is its
single-seed update to float rounding (``tests/learning/test_seeds.py``).
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import nn
from torchrl.modules import PopArtValueNorm

from covrl.learning.models.mlp import AgentMLP


class Seeds(nn.Module):
    """S copies of one network, its parameters and buffers stacked ``[S, ...]`` (``params``).
    ``forward(*inputs)``: each input's leading dim split into S equal parts, part ``s`` run by
    copy ``s``, the outputs put back in the same order: ``[S * L, ...] -> [S * L, ...]`` (or
    ``[S, L, ...] -> [S, L, ...]``)."""

    def __init__(self, nets: list[nn.Module]):
        super().__init__()
        self.seeds = len(nets)
        self.params = TensorDict.from_modules(*nets, as_module=True)
        # the architecture, without weights of its own: each call runs it on a copy's
        self.__dict__["_base"] = copy.deepcopy(nets[0]).to("meta")

    def _one(self, params: TensorDict, *inputs: torch.Tensor) -> torch.Tensor:
        with params.to_module(self._base):
            return self._base(*inputs)

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        parts = [x.unflatten(0, (self.seeds, -1)) for x in inputs]
        return torch.vmap(self._one)(self.params, *parts).flatten(0, 1)

    def copy_to(self, seed: int, net: nn.Module) -> None:
        """Write copy ``seed``'s parameters and buffers into ``net`` (one of the networks it
        was built from, or one like them)."""
        TensorDict.from_module(net).data.update_(self.params[seed].data)


def _network(module: TensorDictModuleBase) -> TensorDictModule:
    """The one ``TensorDictModule`` in ``module`` (an actor or a critic) whose network holds
    all of its parameters."""
    total = sum(p.numel() for p in module.parameters())
    for m in module.modules():
        if isinstance(m, TensorDictModule) and not isinstance(m, TensorDictSequential) \
                and sum(p.numel() for p in m.module.parameters()) == total:
            return m
    raise ValueError(f"train.seeds cannot stack {type(module).__name__}: its parameters are "
                     f"not all in one network")


def _mlps(net: nn.Module) -> list[AgentMLP] | None:
    """The :class:`AgentMLP` layers of ``net`` where they hold all of its parameters."""
    mlps = [m for m in net.modules() if isinstance(m, AgentMLP)]
    held = sum(p.numel() for m in mlps for p in m.parameters())
    return mlps if mlps and held == sum(p.numel() for p in net.parameters()) else None


def stack_networks(nets: list[nn.Module]) -> nn.Module:
    """One network computing ``nets[s]`` on part ``s`` of its inputs' leading dim. Made of
    :class:`AgentMLP` layers (``model=mlp``, MAPPO's state critic): a copy whose layers are
    :meth:`AgentMLP.stack_` of theirs, the seeds in the layers' own batched matmuls (``vmap``
    over them copied and added about 15% to a paper-recipe update, 2 cores). Any other:
    :class:`Seeds`."""
    if _mlps(nets[0]) is None:
        return Seeds(nets)
    out = copy.deepcopy(nets[0])
    for mine, *theirs in zip(_mlps(out), *map(_mlps, nets), strict=True):
        mine.stack_(theirs)
    return out


def copy_seed(stacked: nn.Module, seed: int, net: nn.Module) -> None:
    """Write seed ``seed``'s weights of ``stacked`` (:func:`stack_networks`) into ``net``."""
    if isinstance(stacked, Seeds):
        stacked.copy_to(seed, net)
        return
    for mine, theirs in zip(_mlps(stacked), _mlps(net), strict=True):
        mine.copy_to(seed, theirs)


def stack(modules: list[TensorDictModuleBase]) -> TensorDictModuleBase:
    """One module that runs ``modules[s]`` on part ``s`` of its batch: ``modules[0]`` with its
    network (:func:`_network`) replaced by :func:`stack_networks` of all of theirs; the module
    itself when there is one."""
    if len(modules) == 1:
        return modules[0]
    stacked = copy.deepcopy(modules[0])
    _network(stacked).module = stack_networks([_network(m).module for m in modules])
    return stacked


def unstack(stacked: TensorDictModuleBase, modules: list[TensorDictModuleBase]) -> None:
    """Write each seed's weights of ``stacked`` (:func:`stack` of ``modules``) into its own
    module, which then is that seed's single-seed actor or critic."""
    if len(modules) == 1:
        return
    for seed, module in enumerate(modules):
        copy_seed(_network(stacked).module, seed, _network(module).module)


class SeedsPopArt(PopArtValueNorm):
    """TorchRL's PopArt (``train.value_norm``) for each seed on its own: value targets
    ``[S, ..., *shape]``, statistics ``[S, *shape]`` over each seed's targets."""

    def __init__(self, seeds: int, shape: tuple[int, ...], device=None):
        super().__init__(shape=(seeds, *shape), device=device)

    def _check_trailing_shape(self, value_target: torch.Tensor) -> tuple[int, ...]:
        ok = value_target.shape[0] == self.shape[0] and \
            value_target.shape[-(len(self.shape) - 1):] == self.shape[1:]
        if not ok:
            raise ValueError(f"SeedsPopArt for shape {tuple(self.shape)} got value targets of "
                             f"shape {tuple(value_target.shape)} ([seeds, ..., *shape])")
        return tuple(range(1, value_target.ndim - len(self.shape) + 1))

    def _per_seed(self, stat: torch.Tensor, value: torch.Tensor) -> torch.Tensor:
        middle = value.ndim - len(self.shape)
        return stat.reshape(stat.shape[0], *([1] * middle), *stat.shape[1:])

    def normalize(self, value_target: torch.Tensor) -> torch.Tensor:
        mean, var = self._running_stats()
        return (value_target - self._per_seed(mean, value_target)) / \
            self._per_seed(var, value_target).sqrt()

    def denormalize(self, normalised_value: torch.Tensor) -> torch.Tensor:
        mean, var = self._running_stats()
        return normalised_value * self._per_seed(var, normalised_value).sqrt() + \
            self._per_seed(mean, normalised_value)


def clip_grad_norm(params: list[torch.Tensor], max_norm: float, seeds: int) -> torch.Tensor:
    """``torch.nn.utils.clip_grad_norm_`` of each seed's gradient on its own (every parameter's
    leading dim S parts, seed-major, where ``seeds`` > 1); returns the norms before clipping,
    ``[S]`` (a scalar for one seed)."""
    if seeds == 1:
        return torch.nn.utils.clip_grad_norm_(params, max_norm)
    grads = [p.grad for p in params if p.grad is not None]
    norm = torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(
        g.reshape(seeds, -1), dim=1) for g in grads]), dim=0)  # clip_grad_norm_'s order
    scale = (max_norm / (norm + 1e-6)).clamp(max=1.0)  # clip_grad_norm_'s own formula
    for g in grads:
        g.unflatten(0, (seeds, -1)).mul_(scale.reshape(seeds, *([1] * g.ndim)))
    return norm


def seeds_of(train_cfg) -> list[int]:
    """The seeds a training trains: ``train.seeds``, else ``[train.seed]``."""
    return list(train_cfg.seeds) or [train_cfg.seed]


def env_seed(seeds: list[int]) -> int:
    """The start-state seed of the env that ``seeds`` share (one generator draws all
    ``S * num_envs`` envs' start states): the seed itself for one, else distinct for every
    list of seeds."""
    if len(seeds) == 1:
        return seeds[0]
    return int(np.random.SeedSequence(list(seeds)).generate_state(1)[0])
