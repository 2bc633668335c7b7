# Section IV's evaluation: 10 episodes from distinct seeded initial conditions.
defaults:
  - eval_schema
  - _self_
episodes: 10
seed: 1000                  # seed of the evaluation initial conditions (distinct from training)
sample: false               # false: argmax actions; true: sample from the policy
collision_resolution: false # the paper turns it off after training
gif: true                   # write rollout.gif of the first evaluation episode
failures: 0                 # agents of each episode (drawn from seed) that fail at failure_step
failure_step: 250           # the step at which they fail; the robustness table's setting
