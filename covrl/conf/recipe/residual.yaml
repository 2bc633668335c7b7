# @package _global_
# recipe=shared as a residual policy on the formation sweep, trained on the awareness reward
# (docs/training.md, "A residual on the formation sweep"): the actor's logits plus
# model.prior_logit on the move the formation sweep takes, so it starts as that sweep and PPO
# learns where to leave it; its reward is the own map's mean Z, what the evaluation measures.
# NOT decentralised: the formation sweep reads every agent's position (as the baselines do),
# so this policy does too. recipe=covrl is the decentralised residual: model.prior=formation_local
# (each follower reads its linked neighbours only), with model.no_reversal (docs/training.md).
recipe: residual
env:
  shield: true
  reward: awareness
model:
  share_params: true
  prior: formation
