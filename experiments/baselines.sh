#!/usr/bin/env bash
# Every baseline on the rows of the learning experiments (three Table I rows, two held-out
# configurations, two configurations held out until the residual recipes took 64-64, and N = 7 sigma = 6
# R = 7, held out until tree_residual_*_v1 took the searched PPO values, the last three);
# seconds each. Resumable like every covrl run.
#   BASELINES=formation bash experiments/baselines.sh   # only these baselines again
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-multirun/learning_baselines}
for b in ${BASELINES:-random lawnmower greedy formation formation_local formation_tree}; do
  for row in "2 7 15 [30,30]" "4 5 5 [30,30]" "6 7 5 [30,30]" "3 6 8 [30,30]" "5 4 10 [24,24]" \
             "5 6 6 [30,30]" "3 4 10 [20,20]" "7 6 7 [30,30]"; do
    set -- $row
    .venv/bin/covrl-baseline baseline=$b env.n_agents=$1 env.sensing_radius=$2 env.comm_range=$3 \
      env.grid_size=$4 eval.gif=false threads=1 \
      hydra.run.dir=$out/${b}_N$1_s$2_R$3_g${4//[\[\],]/} 2>&1 | grep -v Warn | tail -1
  done
done
