# @package _global_
# Frozen (was `recipe=residual`). Ingredients: shield + shared parameters + the awareness
# reward + a hand-written prior that picks the moves: PPO's logits are added to
# model.prior_logit on the move of the centralised formation sweep (baseline=formation, which
# reads every agent's position, so this team is NOT decentralised). Runs with either algo.
recipe: formation_residual_v1
env:
  shield: true
  reward: awareness
model:
  share_params: true
  prior: formation
