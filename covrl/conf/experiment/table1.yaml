# @package _global_
# Table I of the paper, IPPO and MAPPO: 3 N x 2 sigma x 2 R x 2 algorithms x seeds.
#   covrl-train -m experiment=table1                          # one seed (train.seed=0)
#   covrl-train -m experiment=table1 train.seed=0,1,2         # three seeds, for error bars
#   covrl-train -m experiment=table1 hydra/launcher=local     # 2 runs at a time, one core each
# The sweep dir is fixed, so re-running an interrupted sweep skips the runs that already
# wrote results.json and resumes the ones that left a checkpoint.
hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/table1
    subdir: ${algo.name}_${recipe}_N${env.n_agents}_s${env.sensing_radius}_R${env.comm_range}_seed${train.seed}
  sweeper:
    params:
      env.n_agents: 2,4,6
      env.sensing_radius: 5.0,7.0
      env.comm_range: 5.0,15.0
      algo: ippo,mappo
      train.seed: "0"
