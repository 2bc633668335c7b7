# @package _global_
# Frozen. Ingredients: recipe=student_ppo_v1's pieces (the decentralised student, model=gnn;
# the centralised rollout teacher's demonstrations with soft labels at temperature 0.05; IPPO
# fine-tuning under the connectivity shield on the awareness reward, entropy coefficient
# 0.001, the critic alone for the first 2 iterations; the move rule) over eight
# configurations at once: N 2, 4, 6, sigma 5 and 7, R 5 and 15 on 30 x 30, the warehouse and
# rooms maps, agents failing at N6 (failure_prob 0.0005 a step: 1.3 of 6 an episode on
# average). DAgger: 2 rounds of 16 teacher-driven episodes in each configuration (256
# episodes); PPO: 120 iterations, iteration i in configuration i mod 8 (15 each, 1,920
# episodes), each configuration's targets normalised by its own statistics; the last actor
# is the policy (no selection). 2,176 episodes in all. No hand-written controller at run
# time. Its own env (evaluated at the end) is the default N4 sigma5 R15, a Table I row it does
# not learn. The pillars map, N = 8 to 16 and the 60 x 60 grid are never trained on.
defaults:
  - student_ppo_v1
  - _self_
recipe: student_universal_ppo_v1
train:
  dagger_iterations: 2
  episodes: 1920
  select_every: 0
  configs:
    - {n_agents: 2, sensing_radius: 5, comm_range: 5}
    - {n_agents: 2, sensing_radius: 7, comm_range: 15}
    - {n_agents: 4, sensing_radius: 5, comm_range: 5}
    - {n_agents: 4, sensing_radius: 7, comm_range: 15}
    - {n_agents: 6, sensing_radius: 5, comm_range: 15}
    - {n_agents: 6, sensing_radius: 7, comm_range: 5, failure_prob: 0.0005}
    - {n_agents: 4, sensing_radius: 5, comm_range: 15, obstacles: warehouse}
    - {n_agents: 4, sensing_radius: 5, comm_range: 15, obstacles: rooms}
