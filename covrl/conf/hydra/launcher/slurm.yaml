# A Slurm cluster through submitit: one job per run.
#   covrl-train -m experiment=table1 hydra/launcher=slurm hydra.launcher.partition=<yours>
defaults:
  - submitit_slurm

timeout_min: 120
cpus_per_task: 2
mem_gb: 8
tasks_per_node: 1
nodes: 1
