# covrl-train: train a team with PPO (IPPO or MAPPO), then evaluate it (Table I metrics).
# Every value is typed by covrl/config.py; `covrl-train --cfg job` prints the composed config.
# `device` (cpu | cuda | cuda:0 ...) and `threads` (torch intra-op threads, null: torch's
# default) are top-level keys, the same in covrl-evaluate and covrl-baseline.
defaults:
  - config_schema
  - env: paper
  - algo: ippo
  - model: mlp
  - train: default
  - logger: tensorboard
  - eval: default
  # a whole set-up at once (covrl/conf/recipe/, frozen): paper | shield_shared_v1 | formation_residual_v1 | local_residual_v1 | local_residual_wide_v1 | tree_residual_ippo_v1 | tree_residual_mappo_v1 | student_dagger_v1 | student_soft_v1 | student_universal_v1 | student_ppo_v1 | student_universal_ppo_v1; covrl: the current best
  - recipe: paper
  - _self_
  - experiment: null       # e.g. experiment=table1 (conf/experiment/)

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${algo.name}_${recipe}_N${env.n_agents}_s${env.sensing_radius}_R${env.comm_range}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${algo.name}_${recipe}_N${env.n_agents}_s${env.sensing_radius}_R${env.comm_range}_seed${train.seed}
  job:
    chdir: false
