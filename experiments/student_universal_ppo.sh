#!/usr/bin/env bash
# recipe=student_universal_ppo_v1: one decentralised student over eight configurations
# (DAgger on the centralised teacher's demonstrations, then PPO, iteration i in configuration
# i mod 8), trained once from nothing, then scored with experiments/universal_eval.sh on the
# validation start states (eval seed 2000) beside the baselines. Alone on the machine it may
# use both cores (THREADS=2); resumable (a stopped run goes on from its last labelled round or
# checkpoint, a scored task is skipped).
#   bash experiments/student_universal_ppo.sh <out> [seed]
# The test start states, once the recipe is final:
#   SEED=9000 EPISODES=100 bash experiments/universal_eval.sh <out>/universal_test \
#     universal_seed<seed>=<out>/student_universal_ppo_v1_seed<seed>
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: experiments/student_universal_ppo.sh <out> [seed]}
seed=${2:-0}
bin=${BIN:-.venv/bin}
run=$out/student_universal_ppo_v1_seed$seed
[ -f "$run/results.json" ] || "$bin/covrl-train" recipe=student_universal_ppo_v1 \
  train.seed="$seed" eval.seed=2000 eval.episodes=50 eval.gif=false threads="${THREADS:-1}" \
  logger=csv hydra.run.dir="$run"
bash experiments/universal_eval.sh "$out/validation" "universal_seed$seed=$run"
