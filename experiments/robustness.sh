#!/usr/bin/env bash
# Agents that fail: recipe=shield_shared_v1 trained at N = 6, sigma = 7, R = 5 (two seeds, no failures in
# training), then scored with 0, 1 and 2 agents of each episode failing at step 250, beside
# every baseline under the same failures. Resumable: finished runs are skipped.
#   bash experiments/robustness.sh [OUT]   (default: multirun/robustness)
#   BASELINES=formation bash experiments/robustness.sh   # only these baselines again
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-multirun/robustness}
env="env.n_agents=6 env.sensing_radius=7.0 env.comm_range=5.0"
for seed in 0 1; do
  run=$out/ippo_shared_N6_s7_R5_seed$seed
  # shellcheck disable=SC2086
  [ -f "$run/results.json" ] || .venv/bin/covrl-train recipe=shield_shared_v1 $env train.seed=$seed \
    threads=1 logger=csv eval.gif=false hydra.run.dir="$run" 2>&1 | grep -v Warn | tail -1
  for k in 1 2; do
    [ -f "$run/fail_$k/evaluation.json" ] || .venv/bin/covrl-evaluate \
      checkpoint="$run/checkpoints/last.pt" eval.failures=$k output="$run/fail_$k" \
      eval.gif=false threads=1 hydra.run.dir="$run/fail_$k/hydra" 2>&1 | grep -v Warn \
      | tail -2 | head -1
  done
done
for b in ${BASELINES:-random lawnmower greedy formation}; do
  for k in 0 1 2; do
    # shellcheck disable=SC2086
    .venv/bin/covrl-baseline baseline=$b $env eval.failures=$k eval.gif=false threads=1 \
      hydra.run.dir="$out/baselines/${b}_fail$k" 2>&1 | grep -v Warn | tail -1
  done
done
