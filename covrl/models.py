"""Actor, critic and PPO loss builders; the one place where IPPO and MAPPO differ.

Both algorithms use the same decentralised actors (each agent acts on its own observation,
section III-B-2). The critic of IPPO sees its own agent's observation; the critic of MAPPO
sees every agent's observation (``MultiAgentMLP(centralized=True)``). That flag,
``algo.centralised_critic``, is the whole difference.
"""

from __future__ import annotations

from tensordict.nn import TensorDictModule
from torch import nn
from torch.distributions import Categorical
from torchrl.modules import MultiAgentMLP, PopArtValueNorm, ProbabilisticActor, ValueOperator
from torchrl.objectives.multiagent import IPPOLoss, MAPPOLoss

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh}
OBSERVATION = ("agents", "observation")
ACTION = ("agents", "action")


def _mlp(env, model_cfg, n_outputs: int, centralized: bool, device) -> MultiAgentMLP:
    return MultiAgentMLP(
        n_agent_inputs=env.observation_spec[OBSERVATION].shape[-1],
        n_agent_outputs=n_outputs,
        n_agents=env.n_agents,
        centralized=centralized,
        share_params=model_cfg.share_params,
        num_cells=list(model_cfg.num_cells),
        activation_class=ACTIVATIONS[model_cfg.activation],
        device=device,
    )


def make_actor(env, model_cfg, device) -> ProbabilisticActor:
    """Section IV: hidden layers of ``num_cells`` then 5 logits, a categorical over eq. (6).

    Deterministic exploration (evaluation) takes the argmax action.
    """
    n_actions = env.full_action_spec_unbatched[ACTION].space.n
    logits = TensorDictModule(
        _mlp(env, model_cfg, n_actions, centralized=False, device=device),
        in_keys=[OBSERVATION],
        out_keys=[("agents", "logits")],
    )
    return ProbabilisticActor(
        module=logits,
        spec=env.full_action_spec_unbatched,
        in_keys=[("agents", "logits")],
        out_keys=[ACTION],
        distribution_class=Categorical,
        return_log_prob=True,
    )


def make_critic(env, model_cfg, algo_cfg, device) -> ValueOperator:
    """One value per agent ``[B, N, 1]``; centralised for MAPPO, local for IPPO."""
    return ValueOperator(
        module=_mlp(env, model_cfg, 1, centralized=algo_cfg.centralised_critic, device=device),
        in_keys=[OBSERVATION],
        out_keys=[("agents", "state_value")],
    )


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
