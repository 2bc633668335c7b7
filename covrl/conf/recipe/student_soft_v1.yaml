# @package _global_
# Frozen. Ingredients: the decentralised student (model=gnn: each agent's window and coarse
# map, 2 rounds of messages over the links, one network for all) cloning the centralised
# rollout teacher's demonstrations (3 rounds of 16 episodes in which the teacher drives, 48
# episodes in all; the teacher only labels) with soft labels at temperature 0.05, no PPO; the
# connectivity shield and the move rule (no agent undoes its own last move). No hand-written
# controller at run time. The temperature and the rule were chosen on validation start
# states at N4 sigma5 R5 (journal note 67).
defaults:
  - override /model: gnn
  - _self_
recipe: student_soft_v1
env:
  shield: true
  view_radius: 8
  coarse_size: 8
  last_move: true
model:
  no_reversal: true
train:
  num_envs: 16
  episodes: 0
  dagger_iterations: 3
  dagger_beta: 1.0
  dagger_temperature: 0.05
