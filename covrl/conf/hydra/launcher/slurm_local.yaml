# The Slurm path without Slurm: submitit runs the jobs as local processes (for testing).
#   covrl-train -m experiment=table1 hydra/launcher=slurm_local
defaults:
  - submitit_local

timeout_min: 120
cpus_per_task: 1
