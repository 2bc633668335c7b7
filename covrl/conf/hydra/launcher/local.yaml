# Parallel runs on this machine: one job per core, each with one torch thread.
#   covrl-train -m experiment=table1 hydra/launcher=local threads=1
defaults:
  - joblib

n_jobs: 2
