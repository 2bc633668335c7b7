#!/usr/bin/env bash
# Train on N = 4, run on M = 2..8: recipe=shield_shared_v1 (shared parameters, so its weights do not
# depend on N) at the paper preset (30 x 30, sigma = 5, R = 15), two seeds, each evaluated at
# every M, beside every baseline at every M. Resumable: finished runs are skipped.
#   bash experiments/generalisation.sh [OUT]   (default: multirun/generalisation)
#   BASELINES=formation bash experiments/generalisation.sh   # only these baselines again
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-multirun/generalisation}
for seed in 0 1; do
  run=$out/ippo_shared_N4_seed$seed
  [ -f "$run/results.json" ] || .venv/bin/covrl-train recipe=shield_shared_v1 train.seed=$seed threads=1 logger=csv \
    eval.gif=false hydra.run.dir="$run" 2>&1 | grep -v Warn | tail -1
  for m in 2 3 4 5 6 7 8; do
    [ -f "$run/on_M$m/evaluation.json" ] || .venv/bin/covrl-evaluate \
      checkpoint="$run/checkpoints/last.pt" env.n_agents=$m output="$run/on_M$m" eval.gif=false \
      threads=1 hydra.run.dir="$run/on_M$m/hydra" 2>&1 | grep -v Warn | tail -2 | head -1
  done
done
for b in ${BASELINES:-random lawnmower greedy formation}; do
  for m in 2 3 4 5 6 7 8; do
    .venv/bin/covrl-baseline baseline=$b env.n_agents=$m eval.gif=false threads=1 \
      hydra.run.dir="$out/baselines/${b}_M$m" 2>&1 | grep -v Warn | tail -1
  done
done
