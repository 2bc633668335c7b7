# @package _global_
# Frozen. Ingredients: recipe=student_soft_v1 (the decentralised student, model=gnn, cloning
# the centralised rollout teacher's demonstrations with soft labels at temperature 0.05: 48
# teacher-driven episodes; the connectivity shield and the move rule), then 400 episodes of
# IPPO fine-tuning under the shield at the paper's learning rate (a fresh Adam), on the
# awareness reward (the level of Z in place of (8a), (8b)), the entropy coefficient a tenth of
# the paper's, the critic trained alone for the first 2 iterations, and the actor kept by
# selection on train.select_seed's start states. 448 episodes in all. No hand-written
# controller at run time. The reward was chosen on validation start states at N4 sigma5 R5
# (journal note 73), the rest in note 72.
defaults:
  - student_soft_v1
  - _self_
recipe: student_ppo_v1
env:
  reward: awareness
train:
  episodes: 400
  entropy_coef: 0.001
  critic_only_iterations: 2
  select_every: 5
