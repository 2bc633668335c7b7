"""Actor, critic and PPO loss builders; the one place where IPPO and MAPPO differ.

Both algorithms use the same decentralised actors (each agent acts on its own observation,
section III-B-2). The critic of IPPO sees its own agent's observation; the critic of MAPPO
sees every agent's observation (``MultiAgentMLP(centralized=True)``). That flag,
``algo.centralised_critic``, is the whole difference.

What an agent observes is ``model.inputs``: keys under ``"agents"``, flattened per agent and
concatenated (``observation``, the paper's, or the learning views of
:mod:`covrl.envs.views`). Where the env outputs the shield's ``("agents", "action_mask")``,
the actor samples only allowed moves (``MaskedCategorical``).
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torch.distributions import Categorical
from torchrl.modules import (
    MaskedCategorical,
    MultiAgentMLP,
    PopArtValueNorm,
    ProbabilisticActor,
    ValueOperator,
)
from torchrl.objectives.multiagent import IPPOLoss, MAPPOLoss

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh}
ACTION = ("agents", "action")
MASK = ("agents", "action_mask")


class OnInputs(nn.Module):
    """``net`` on each agent's inputs, each flattened over its trailing ``dims[i]`` dimensions
    and concatenated. One module, so the concatenation is not a key the collector would store
    with every frame (the paper's observation alone is 72 MB per iteration)."""

    def __init__(self, net: nn.Module, dims: list[int]):
        super().__init__()
        self.net, self.dims = net, dims

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        flat = [x.flatten(x.dim() - d) for x, d in zip(inputs, self.dims, strict=True)]
        # one input needs no copy (cat would make one of the paper's 902 floats per agent)
        return self.net(flat[0] if len(flat) == 1 else torch.cat(flat, -1))


def _inputs(env, model_cfg) -> tuple[list, list[int], int]:
    """The keys of ``model.inputs``, their numbers of trailing dims after ``[B, N]``, and the
    number of features ``F`` they flatten to."""
    specs = env.observation_spec["agents"]
    missing = [k for k in model_cfg.inputs if k not in specs.keys()]
    if missing:
        raise ValueError(f"model.inputs={list(model_cfg.inputs)} is not allowed: the env "
                         f"outputs no {missing} (local_view needs env.view_radius > 0, "
                         f"coarse_view env.coarse_size > 0)")
    shapes = [specs[k].shape[2:] for k in model_cfg.inputs]
    return ([("agents", k) for k in model_cfg.inputs], [len(s) for s in shapes],
            sum(s.numel() for s in shapes))


def _mlp(env, model_cfg, n_inputs: int, n_outputs: int, centralized: bool,
         device) -> MultiAgentMLP:
    return MultiAgentMLP(
        n_agent_inputs=n_inputs,
        n_agent_outputs=n_outputs,
        n_agents=env.n_agents,
        centralized=centralized,
        share_params=model_cfg.share_params,
        num_cells=list(model_cfg.num_cells),
        activation_class=ACTIVATIONS[model_cfg.activation],
        device=device,
    )


def make_actor(env, model_cfg, device) -> ProbabilisticActor:
    """Section IV: hidden layers of ``num_cells`` then 5 logits, a categorical over eq. (6)
    (masked by the shield where the env has one). Deterministic exploration (evaluation)
    takes the most likely allowed action."""
    n_actions = env.full_action_spec_unbatched[ACTION].space.n
    in_keys, dims, n_inputs = _inputs(env, model_cfg)
    mlp = _mlp(env, model_cfg, n_inputs, n_actions, centralized=False, device=device)
    logits = TensorDictModule(OnInputs(mlp, dims), in_keys=in_keys,
                              out_keys=[("agents", "logits")])
    masked = MASK in env.observation_spec.keys(True)
    return ProbabilisticActor(
        module=logits,
        spec=env.full_action_spec_unbatched,
        in_keys={"logits": ("agents", "logits"), **({"mask": MASK} if masked else {})},
        out_keys=[ACTION],
        distribution_class=MaskedCategorical if masked else Categorical,
        return_log_prob=True,
    )


def make_critic(env, model_cfg, algo_cfg, device) -> ValueOperator:
    """One value per agent ``[B, N, 1]``; centralised for MAPPO, local for IPPO."""
    in_keys, dims, n_inputs = _inputs(env, model_cfg)
    mlp = _mlp(env, model_cfg, n_inputs, 1, centralized=algo_cfg.centralised_critic,
               device=device)
    return ValueOperator(module=OnInputs(mlp, dims), in_keys=in_keys,
                         out_keys=[("agents", "state_value")])


def make_loss(actor, critic, env, algo_cfg, train_cfg, device):
    """IPPOLoss / MAPPOLoss (the same clipped objective; named for what the critic sees),
    with per-agent advantage normalisation and multi-agent GAE."""
    loss_class = MAPPOLoss if algo_cfg.centralised_critic else IPPOLoss
    value_norm = (PopArtValueNorm(shape=(env.n_agents, 1), device=device)
                  if train_cfg.value_norm else None)
    loss = loss_class(
        actor,
        critic,
        value_norm=value_norm,
        clip_epsilon=train_cfg.clip_epsilon,
        entropy_coeff=train_cfg.entropy_coef,
        critic_coeff=train_cfg.critic_coef,
        normalize_advantage=True,
    )
    loss.set_keys(
        reward=("agents", "reward"),
        action=ACTION,
        sample_log_prob=("agents", "action_log_prob"),
        value=("agents", "state_value"),
        done="done",
        terminated="terminated",
    )
    loss.make_value_estimator(gamma=train_cfg.gamma, lmbda=train_cfg.lmbda)
    return loss
