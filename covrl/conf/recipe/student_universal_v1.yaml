# @package _global_
# Frozen. Ingredients: recipe=student_soft_v1 (the decentralised student, model=gnn, cloning
# the centralised rollout teacher's demonstrations with soft labels at temperature 0.05, no
# PPO; the connectivity shield and the move rule; no hand-written controller at run time),
# one network over four configurations: 3 rounds of 16 teacher-driven episodes in each of
# three Table I rows and the warehouse map (192 episodes). Each configuration's rounds are the
# ones its specialist (recipe=student_soft_v1 there, same seed) labels, so
# train.dagger_data=[<the specialists' dagger/ folders>] learns it without the teacher's cost.
# No failures in training. Its own env (evaluated at the end) is N4 sigma5 R15, a Table I
# row it does not learn.
defaults:
  - student_soft_v1
  - _self_
recipe: student_universal_v1
train:
  configs:
    - {n_agents: 2, sensing_radius: 7, comm_range: 15}
    - {n_agents: 4, sensing_radius: 5, comm_range: 5}
    - {n_agents: 4, sensing_radius: 7, comm_range: 5}
    - {n_agents: 4, sensing_radius: 5, comm_range: 15, obstacles: warehouse}
