# @package _global_
# Frozen (was `recipe=shared`). Ingredients: the paper's set-up + the connectivity shield
# (env.shield) + one actor and critic shared by all agents (model.share_params). No
# hand-written prior. Runs with algo=ippo or algo=mappo.
recipe: shield_shared_v1
env:
  shield: true
model:
  share_params: true
