# @package _global_
# Frozen. Ingredients: the decentralised student (model=gnn: each agent's window and coarse
# map, 2 rounds of messages over the links, one network for all) imitating the centralised
# rollout teacher by DAgger (6 rounds of 16 episodes, 96 episodes in all; the teacher only
# labels), no PPO; the connectivity shield. No hand-written controller at run time.
defaults:
  - override /model: gnn
  - _self_
recipe: student_dagger_v1
env:
  shield: true
  view_radius: 8
  coarse_size: 8
train:
  num_envs: 16
  episodes: 0
  dagger_iterations: 6
