#!/usr/bin/env bash
# How much the teacher's quality matters: the decentralised student of journal note 66
# imitating a baseline (train.teacher=greedy | formation_tree) instead of the centralised
# rollout teacher, two seeds a cell, scored on validation start states (eval seed 2000,
# 50 episodes), never on the test seed. Cells: bc (3 rounds of the teacher's own
# demonstrations, as note 66's `hard`), dagger (6 rounds, beta 0.5 ** k, every step labelled):
#   experiments/teacher_quality.sh <out dir> [teacher ...]
# CELLS (bc dagger) picks the cells, VIEW (8) the window's radius (env.view_radius).
# Runs two at a time; a finished run (its results.json) is skipped, so it resumes.
set -euo pipefail
out=$1
shift
teachers=("${@:-greedy formation_tree}")
bin=${BIN:-.venv/bin}
declare -A cell=([bc]="train.dagger_iterations=3 train.dagger_beta=1.0"
  [dagger]="train.dagger_iterations=6 train.dagger_beta=0.5")
run() {  # teacher cell seed
  local dir="$out/$1_$2_seed$3"
  [[ -f $dir/results.json ]] && return
  # shellcheck disable=SC2086
  $bin/covrl-train model=gnn env.view_radius="${VIEW:-8}" env.coarse_size=8 env.shield=true \
    env.last_move=true env.n_agents=4 env.sensing_radius=5 env.comm_range=5 \
    train.num_envs=16 train.episodes=0 train.teacher="$1" ${cell[$2]} train.seed="$3" \
    logger=csv threads=1 eval.seed=2000 eval.episodes=50 eval.gif=false \
    hydra.run.dir="$dir" > "$dir.log" 2>&1
}
mkdir -p "$out"
for c in ${CELLS:-bc dagger}; do
  for t in ${teachers[*]}; do
    run "$t" "$c" 0 &
    run "$t" "$c" 1 &
    wait
  done
done
