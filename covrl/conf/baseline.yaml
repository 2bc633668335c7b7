# covrl-baseline baseline=<random|lawnmower|greedy|formation|formation_local|formation_tree>:
# score a non-learned controller with the same evaluation as the learned policies (Table I
# metrics). `device` and `threads` (covrl/config.py, RunConfig) apply as in covrl-train. The
# twelve paper configurations for every baseline:
#   covrl-baseline -m baseline=random,lawnmower,greedy,formation,formation_local,formation_tree \
#     env.n_agents=2,4,6 env.sensing_radius=5,7 env.comm_range=5,15
defaults:
  - baseline_run_schema
  - baseline: greedy
  - env: paper
  - eval: default
  - _self_

hydra:
  run:
    dir: outputs/baselines/${now:%Y-%m-%d}/${now:%H-%M-%S}_${baseline.name}_N${env.n_agents}_s${env.sensing_radius}_R${env.comm_range}
  sweep:
    dir: multirun/baselines/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${baseline.name}_N${env.n_agents}_s${env.sensing_radius}_R${env.comm_range}
  job:
    chdir: false
