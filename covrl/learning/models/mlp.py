"""``model=mlp``: each agent's inputs flattened and concatenated, then an MLP (section IV:
hidden layers of ``model.num_cells``), one per agent or one shared by all."""

from __future__ import annotations

import torch
from torch import nn

from covrl.learning.models import ModelConfig, inputs_of, model

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh}


class OnInputs(nn.Module):
    """``net`` on each agent's inputs, each flattened over its trailing dimensions and
    concatenated. One module, so the concatenation is not a key the collector would store
    with every frame (the paper's observation alone is 72 MB per iteration)."""

    def __init__(self, net: nn.Module, dims: list[int]):
        super().__init__()
        self.net = net
        self.flatten = nn.ModuleList(nn.Flatten(-d) for d in dims)

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        flat = [f(x) for f, x in zip(self.flatten, inputs, strict=True)]
        # one input needs no copy (cat would make one of the paper's 902 floats per agent)
        return self.net(flat[0] if len(flat) == 1 else torch.cat(flat, -1))


class AgentMLP(nn.Module):
    """One MLP per agent, or one for all (``share_params``), on ``[..., N, F]`` inputs, out
    ``[..., N, n_outputs]``; ``centralized``: each agent's MLP reads every agent's inputs.

    What TorchRL's ``MultiAgentMLP`` computes, without its ``vmap`` and
    ``TensorDict.to_module`` on every call: those cost the paper's four 902-256-256 actors
    0.96 ms a call at the training's B = 10 (0.32 ms here) and 47 ms a minibatch forward and
    backward (32 ms here), ``docs/performance.md``. Per-agent layers are one batched matmul
    over weights ``[N, in, out]``; shared layers one matmul over all agents. Initialised as
    ``nn.Linear`` is: weights and biases uniform in +-1/sqrt(fan_in).

    :meth:`stack_` makes it one module of S seeds' (``train.seeds``, :mod:`covrl.learning.seeds`):
    weights ``[S * groups, in, out]``, seed-major, and the inputs' leading dim split into S
    parts, part ``s`` through seed ``s``'s layers: shared layers in one batched matmul for
    all seeds, per-agent ones seed by seed.
    """

    def __init__(self, n_inputs: int, n_outputs: int, n_agents: int, centralized: bool,
                 share_params: bool, num_cells: list[int], activation: type[nn.Module],
                 device=None):
        super().__init__()
        self.n_agents = n_agents
        self.centralized = centralized
        self.seeds = 1
        sizes = [n_inputs * n_agents if centralized else n_inputs, *num_cells, n_outputs]
        groups = 1 if share_params else n_agents
        self.weights, self.biases = nn.ParameterList(), nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            bound = fan_in ** -0.5
            for params, shape in ((self.weights, (groups, fan_in, fan_out)),
                                  (self.biases, (groups, 1, fan_out))):
                params.append(nn.Parameter(torch.empty(shape, device=device)
                                           .uniform_(-bound, bound)))
        self.activation = activation()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        s = self.seeds
        if s == 1 or (self.weights[0].shape[0] == s and not self.centralized):
            return self.layers(x, list(self.weights), list(self.biases), s)
        # one seed at a time: batching these layers over the seeds needs a copy of the inputs
        # ([S, N, L, F] of [S, L, N, F]), which took longer than the S calls (2 cores)
        # unbind: its backward stacks the seeds' gradients once, where indexing each seed's
        # part of a parameter would add a whole parameter of zeros per seed
        weights, biases = ([p.unflatten(0, (s, -1)).unbind(0) for p in params]
                           for params in (self.weights, self.biases))
        return torch.cat([self.layers(part, [w[k] for w in weights], [b[k] for b in biases], 1)
                          for k, part in enumerate(x.unflatten(0, (s, -1)).unbind(0))])

    def layers(self, x: torch.Tensor, weights: list, biases: list, seeds: int) -> torch.Tensor:
        """The MLPs of ``seeds`` seeds on ``x`` ``[..., N, F]`` (its leading dim S parts):
        several only where they are shared by the agents, one matmul a layer for all."""
        lead, (n, f) = x.shape[:-2], x.shape[-2:]
        x = x.reshape(-1, n, f)  # [L, N, F]
        shared = weights[0].shape[0] == seeds
        if self.centralized:
            h = x.flatten(1).unsqueeze(0)  # [1, L, N*F]: one input for every agent's MLP
        elif shared:
            h = x.reshape(seeds, -1, f)  # [S, L*N / S, F]: all agents in one matmul, no copy
        else:
            h = x.transpose(0, 1)  # [N, L, F]: each agent its own
        for k, (w, b) in enumerate(zip(weights, biases, strict=True)):
            h = torch.baddbmm(b, h, w) if h.shape[0] == w.shape[0] else torch.matmul(h, w) + b
            if k < len(weights) - 1:
                h = self.activation(h)
        if shared and not self.centralized:
            return h.reshape(*lead, n, h.shape[-1])
        h = h.transpose(0, 1)  # [L, N or 1, out]
        return h.expand(-1, self.n_agents, -1).reshape(*lead, self.n_agents, h.shape[-1])

    def stack_(self, nets: list[AgentMLP]) -> None:
        """Become the :meth:`stack` of ``nets`` (of this one's architecture), in place."""
        self.seeds = len(nets)
        for name in ("weights", "biases"):
            for k, param in enumerate(getattr(self, name)):
                param.data = torch.cat([getattr(net, name)[k].data for net in nets])

    def copy_to(self, seed: int, net: AgentMLP) -> None:
        """Write seed ``seed``'s layers of a :meth:`stack_` into ``net``."""
        for name in ("weights", "biases"):
            for mine, theirs in zip(getattr(self, name), getattr(net, name), strict=True):
                theirs.data.copy_(mine.data.unflatten(0, (self.seeds, -1))[seed])


@model("mlp")
def mlp(env, model_cfg: ModelConfig, in_keys, n_outputs: int, centralized: bool, device):
    """An :class:`AgentMLP` on the flattened ``model.inputs``."""
    _, dims, n_inputs = inputs_of(env, model_cfg)
    net = AgentMLP(n_inputs, n_outputs, env.n_agents, centralized, model_cfg.share_params,
                   list(model_cfg.num_cells), ACTIVATIONS[model_cfg.activation], device)
    return OnInputs(net, dims)
