"""IPPO and MAPPO: the critic and the PPO loss, the one place where the two differ.

The critic of IPPO sees its own agent's inputs; the critic of MAPPO sees every agent's
(the model built with ``centralized=True``). That flag, ``algo.centralised_critic``, is the
whole difference; with ``model.critic_state`` MAPPO's critic reads the env's global state
instead (:class:`StateValues`), still a choice of the critic alone.
"""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import PopArtValueNorm, ValueOperator
from torchrl.objectives.multiagent import IPPOLoss, MAPPOLoss

from covrl.learning.models import inputs_of, network
from covrl.learning.models.mlp import ACTIVATIONS, AgentMLP
from covrl.learning.policy import ACTION
from covrl.learning.seeds import SeedsPopArt, seeds_of

ALGOS = {"ippo": False, "mappo": True}  # name -> centralised critic
# eq. (8) times train.reward_scale, what GAE reads (covrl.learning.loop.ppo_update writes it)
LEARNING_REWARD = ("agents", "learning_reward")


class StateValues(nn.Module):
    """MAPPO's critic on the env's global state ``state [..., F]`` (``model.critic_state``):
    one network reads it, with one output per agent, ``[..., N, 1]``. Its first layer is
    N times narrower than that of a critic on every agent's observation (the state holds one
    map, the team's, where the observations hold N)."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.net(state.unsqueeze(-2)).transpose(-1, -2)  # [..., 1, F]: one reader


def critic_reads_state(model_cfg, algo_cfg) -> bool:
    """Whether the critic reads the env's global state (``model.critic_state``, for a
    centralised critic only: IPPO's critic keeps the own inputs)."""
    return algo_cfg.centralised_critic and model_cfg.critic_state


def make_critic(env, model_cfg, algo_cfg, device) -> ValueOperator:
    """One value per agent ``[B, N, 1]``; centralised for MAPPO (on every agent's inputs, or
    on the env's global state with ``model.critic_state``), local for IPPO."""
    if not critic_reads_state(model_cfg, algo_cfg):
        return ValueOperator(module=network(env, model_cfg, 1, algo_cfg.centralised_critic,
                                            device),
                             in_keys=inputs_of(env, model_cfg)[0],
                             out_keys=[("agents", "state_value")])
    if "state" not in env.observation_spec.keys():
        raise ValueError("model.critic_state=true needs the env's global state: build it with "
                         "CoverageEnv(global_state=True), as the training loop does")
    n_inputs = env.observation_spec["state"].shape[-1]
    mlp = AgentMLP(n_inputs, env.n_agents, 1, False, True, list(model_cfg.num_cells),
                   ACTIVATIONS[model_cfg.activation], device)
    return ValueOperator(module=StateValues(mlp), in_keys=["state"],
                         out_keys=[("agents", "state_value")])


def make_loss(actor, critic, env, algo_cfg, train_cfg, device):
    """IPPOLoss / MAPPOLoss (the same clipped objective; named for what the critic sees),
    with per-agent advantage normalisation and multi-agent GAE; for ``train.seeds``' stacked
    actor and critic (:mod:`covrl.learning.seeds`) all of it per seed."""
    loss_class = MAPPOLoss if algo_cfg.centralised_critic else IPPOLoss
    seeds = len(seeds_of(train_cfg))
    value_norm = None
    if train_cfg.value_norm:
        value_norm = (PopArtValueNorm(shape=(env.n_agents, 1), device=device) if seeds == 1
                      else SeedsPopArt(seeds, (env.n_agents, 1), device=device))
    loss = loss_class(
        actor,
        critic,
        value_norm=value_norm,
        clip_epsilon=train_cfg.clip_epsilon,
        entropy_coeff=train_cfg.entropy_coef,
        critic_coeff=train_cfg.critic_coef,
        normalize_advantage=True,
        # seeds side by side (covrl.learning.seeds): minibatches [S, M], each seed's own
        # statistics, and each seed's terms reduced by covrl.learning.loop.ppo_update
        **({} if seeds == 1 else {"normalize_advantage_exclude_dims": (0, -2),
                                  "reduction": "none"}),
    )
    loss.set_keys(
        reward=LEARNING_REWARD,
        action=ACTION,
        sample_log_prob=("agents", "action_log_prob"),
        value=("agents", "state_value"),
        done="done",
        terminated="terminated",
    )
    # no value network: the estimator reads the values covrl.learning.loop.ppo_update writes
    loss.make_value_estimator(gamma=train_cfg.gamma, lmbda=train_cfg.lmbda, value_network=None)
    return loss


def make_optimizer(params, lr: float) -> torch.optim.Adam:
    """Adam, fused: one kernel over all parameters instead of about ten tensor operations for
    each, the same update to float rounding. A step of the paper's networks took 50 ms that
    way on 2 cores, 6 ms fused (``recipe=tree_residual_mappo_v1``'s: 6 ms, 0.8 ms),
    ``docs/performance.md``."""
    return torch.optim.Adam(params, lr=lr, fused=True)
