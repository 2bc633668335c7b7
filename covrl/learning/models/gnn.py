"""``model=gnn``: a decentralised student that sees what an agent can know and talks over
its links.

Each agent encodes what it holds itself, one network for every agent:
- its agent-centred window ``("agents", "local_view")`` (own Z, blocked cells, linked mates),
  through a small CNN;
- the coarse picture of its own map ``("agents", "coarse_view")``, through a linear layer;
- its own normalised position, and the task's constants: sensing radius sigma, comm range R
  (both in cells) and the grid's size;
- where ``model.inputs`` holds ``last_move`` (with ``env.last_move=true``), its own previous
  move, one-hot.

Then ``rounds`` rounds of message passing over the communication links (one round = one
exchange of messages with the linked team-mates, so ``k`` rounds a step are ``k``
communication rounds, ``docs/model.md``): agent j sends agent i ``phi([h_j, (q_j - q_i) / R,
|q_j - q_i| / R])``, agent i averages what its links sent and updates ``h_i += psi([h_i,
mean, degree])``. Agent i's output depends only on the agents within ``rounds`` links of it
(a test holds it). A link is the env's (``a_ij``: within R and both working), computed from the
positions, as each pair of agents knows it from whether its messages arrive.

The weights depend neither on N nor on the grid (the window's side and the coarse grid's are
fixed by the env options ``view_radius`` and ``coarse_size``), so one network runs any team on
any map; the constants sit in buffers that :func:`gnn` fills from the env it is built for.
``centralized`` (MAPPO's critic without ``critic_state``) passes messages between all working
agents instead: each output then reads the whole team.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from omegaconf import MISSING
from torch import nn

from covrl.envs.graph import pair_alive
from covrl.envs.grid import off_diagonal
from covrl.learning.models import ModelConfig, model
from covrl.learning.models.mlp import ACTIVATIONS

INPUTS = ("local_view", "coarse_view", "position", "alive")  # model.inputs, in any order
OPTIONAL = ("last_move",)  # model.inputs may add these
SCALE = 10.0  # cells: sigma, R and the grid's sides enter as numbers of this size


@dataclass
class GNNConfig(ModelConfig):
    rounds: int = MISSING   # message-passing rounds a step (communication rounds)
    hidden: int = MISSING   # width of each agent's state h_i and of its messages


def mlp(sizes: list[int], activation: type[nn.Module], last: bool = True) -> nn.Sequential:
    """Linear layers of ``sizes``, ``activation`` after each (after the last too if ``last``)."""
    layers = []
    for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        layers.append(nn.Linear(a, b))
        if last or k < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


class MessagePassing(nn.Module):
    """Inputs ``local_view [L, N, C, S, S]``, ``coarse_view [L, N, C, c, c]``, ``position
    [L, N, 2]`` (cells), ``alive [L, N, 1]`` and, with ``last_move``, ``last_move [L, N]`` (any
    leading dims ``L``); out ``[L, N, n_outputs]``."""

    def __init__(self, view_side: int, coarse_side: int, channels: int, n_outputs: int,
                 hidden: int, rounds: int, num_cells: list[int], activation: type[nn.Module],
                 centralized: bool, last_move: bool = False):
        super().__init__()
        self.rounds, self.centralized, self.last_move = rounds, centralized, last_move
        self.window = nn.Sequential(
            nn.Conv2d(channels, 16, 3, padding=1), activation(),
            nn.Conv2d(16, 32, 3, stride=2, padding=1), activation(),
            nn.Conv2d(32, 32, 3, stride=2, padding=1), activation(), nn.Flatten()
        ).to(memory_format=torch.channels_last)  # see forward
        side = (((view_side + 1) // 2) + 1) // 2  # after the two stride-2 convolutions
        self.encode = mlp([32 * side * side + channels * coarse_side ** 2 + 6
                           + 5 * last_move, hidden], activation)
        self.message = nn.ModuleList(mlp([hidden + 3, hidden], activation)
                                     for _ in range(rounds))
        self.update = nn.ModuleList(mlp([2 * hidden + 1, hidden], activation, last=False)
                                    for _ in range(rounds))
        self.head = mlp([hidden, *num_cells, n_outputs], activation, last=False)
        # the task's constants, set by gnn() for the env it runs: sigma and R in cells, W, H
        for name in ("sigma", "comm_range", "comm_d2", "width", "height"):
            self.register_buffer(name, torch.tensor(1.0), persistent=False)

    def links(self, position: torch.Tensor, alive: torch.Tensor) -> torch.Tensor:
        """``[L, N, N]`` bool: the env's links (eq. 2's a_ij, within R and both working), or
        every pair of working agents where ``centralized``."""
        n = position.shape[-2]
        both = pair_alive(alive) & off_diagonal(n, position.device)
        if self.centralized:
            return both
        delta = (position.unsqueeze(-3) - position.unsqueeze(-2)).float()
        return both & ((delta * delta).sum(-1) <= self.comm_d2)

    def forward(self, local_view, coarse_view, position, alive, last_move=None) -> torch.Tensor:
        lead, n = position.shape[:-2], position.shape[-2]
        local_view = local_view.reshape(-1, n, *local_view.shape[-3:])
        coarse_view = coarse_view.reshape(-1, n, *coarse_view.shape[-3:])
        position = position.reshape(-1, n, 2)
        alive = alive.reshape(-1, n).bool()
        m = position.shape[0]
        size = torch.stack((self.width, self.height))
        q = position.float()
        constants = torch.stack((self.sigma, *(x.expand(n) for x in (
            self.comm_range, self.width, self.height))), -1) / SCALE  # [N, 4]
        own = [q / (size - 1).clamp_min(1), constants.expand(m, n, 4)]
        if self.last_move:
            own.append(nn.functional.one_hot(last_move.reshape(m, n).long(), 5).float())
        own = torch.cat(own, -1)
        # channels last: oneDNN's convolutions on the CPU, forward and backward, in 0.6 of the
        # time they take in the default layout (docs/performance.md); the same values to
        # float rounding. Not under vmap (train.seeds), which has no channels-last layout
        view = local_view.flatten(0, 1)
        if not torch._C._functorch.is_batchedtensor(view):
            view = view.contiguous(memory_format=torch.channels_last)
        window = self.window(view).view(m, n, -1)
        h = self.encode(torch.cat((window, coarse_view.flatten(2), own), -1))  # [M, N, hid]

        linked = self.links(position, alive)  # [M, N, N]: row i, the agents i hears
        offset = (q.unsqueeze(-3) - q.unsqueeze(-2)) / self.comm_range  # [M, N, N, 2]: q_j - q_i
        edge = torch.cat((offset, offset.norm(dim=-1, keepdim=True)), -1)
        degree = linked.sum(-1, keepdim=True)  # [M, N, 1]
        weight = linked.float() / degree.clamp_min(1)  # a mean over the links; 0 without any
        for phi, psi in zip(self.message, self.update, strict=True):
            sent = phi(torch.cat((h.unsqueeze(-3).expand(m, n, n, -1), edge), -1))
            heard = (weight.unsqueeze(-1) * sent).sum(-2)  # [M, N, hid]
            h = h + psi(torch.cat((h, heard, degree.float() / SCALE), -1))
        return self.head(h).reshape(*lead, n, -1)


@model("gnn", GNNConfig)
def gnn(env, model_cfg: GNNConfig, in_keys, n_outputs: int, centralized: bool, device):
    """A :class:`MessagePassing` network for ``env``: its inputs are ``model.inputs`` (the
    four of ``INPUTS`` and any of ``OPTIONAL``, in any order), its constants the env's sigma,
    R and grid."""
    names = [key[-1] for key in in_keys]
    extra = sorted(set(names) - set(INPUTS))
    if sorted(set(names) & set(INPUTS)) != sorted(INPUTS) or len(set(names)) != len(names) \
            or set(extra) - set(OPTIONAL):
        raise ValueError(f"model.inputs={names} is not allowed: model=gnn reads exactly "
                         f"{list(INPUTS)} (with env.view_radius > 0 and env.coarse_size > 0), "
                         f"and may add {list(OPTIONAL)}")
    if not model_cfg.share_params:
        raise ValueError("model.share_params=false is not allowed with model=gnn: its one "
                         "network serves every agent")
    for key in ("rounds", "hidden"):
        if model_cfg[key] < (0 if key == "rounds" else 1):
            raise ValueError(f"model.{key}={model_cfg[key]!r} is not allowed: model.{key} "
                             f"must be >= {0 if key == 'rounds' else 1}")
    specs = env.observation_spec["agents"]
    view, coarse = specs["local_view"].shape, specs["coarse_view"].shape
    net = MessagePassing(view[-1], coarse[-1], view[-3], n_outputs, model_cfg.hidden,
                         model_cfg.rounds, list(model_cfg.num_cells),
                         ACTIVATIONS[model_cfg.activation], centralized,
                         last_move="last_move" in names).to(device)
    fit_to(net, env)
    return Ordered(net, [names.index(k) for k in (*INPUTS, *extra)])


def fit_to(net: MessagePassing, env) -> None:
    """Set ``net``'s constants to ``env``'s: each agent's sigma_i and R in cells, R's squared
    cell count, and the grid's W and H."""
    p = env.params
    device = net.comm_d2.device
    net.register_buffer("sigma", torch.tensor(p.sensing_radii, device=device) / p.cell_size,
                        persistent=False)
    values = {"comm_range": p.comm_range / p.cell_size, "comm_d2": p.comm_d2,
              "width": p.width, "height": p.height}
    for name, value in values.items():
        net.register_buffer(name, torch.tensor(float(value), device=device), persistent=False)


def retarget(module: nn.Module, env) -> None:
    """Set the constants of every :class:`MessagePassing` network in ``module`` (an actor) to
    ``env``'s (:func:`fit_to`): the same weights then act in another configuration."""
    for net in module.modules():
        if isinstance(net, MessagePassing):
            fit_to(net, env)


class Ordered(nn.Module):
    """``net`` on its inputs taken in ``order`` from the ones given (``model.inputs``'s)."""

    def __init__(self, net: nn.Module, order: list[int]):
        super().__init__()
        self.net, self.order = net, order

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        return self.net(*(inputs[i] for i in self.order))
