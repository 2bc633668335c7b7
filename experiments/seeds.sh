#!/usr/bin/env bash
# Seeds side by side (train.seeds=[0,1,2]) learn what separate runs learn? The paper recipe
# (IPPO, N4 sigma5 R15 as config.yaml sets it, 500 episodes, 10 envs) and recipe=covrl's
# tree_residual_mappo_v1 at the same row, each as one training of three seeds; compared with
# the single-seed runs of the same recipes already committed (docs/results/runs/collectors,
# one-process runs, and docs/results/runs/table1). One training at a time (both cores).
#   experiments/seeds.sh <out dir>
# Writes <out>/<recipe>/seed<s>/results.json; a finished training is skipped, an
# interrupted one resumes from <out>/<recipe>/checkpoints/.
set -euo pipefail
out=$1
bin=${BIN:-.venv/bin}
mkdir -p "$out"
for recipe in paper tree_residual_mappo_v1; do
  "$bin/covrl-train" recipe=$recipe "train.seeds=[0,1,2]" logger=csv eval.gif=false \
    hydra.run.dir="$out/$recipe" > "$out/$recipe.log" 2>&1 || echo "failed: $recipe"
  echo "$(date +%T) $recipe"
done
