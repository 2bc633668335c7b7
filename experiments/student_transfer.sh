#!/usr/bin/env bash
# A trained team on M = 2..8 agents at its own sigma and R, beside greedy and the formation
# sweeps at each M (the 10-episode protocol, eval seed 1000):
#   experiments/student_transfer.sh <run dir> <out dir>
# writes <run dir>/on_M<M>/evaluation.json and <out dir>/<baseline>_M<M>/results.json.
# EVAL_SEED and EPISODES change the protocol (e.g. validation start states: 2000, 20); the
# folders then end in _seed<EVAL_SEED>. A baseline already scored is skipped.
set -euo pipefail
run=$1 out=$2
bin=${BIN:-.venv/bin}
seed=${EVAL_SEED:-1000} episodes=${EPISODES:-10}
tag=$([[ $seed == 1000 && $episodes == 10 ]] || echo "_seed$seed")
protocol="eval.seed=$seed eval.episodes=$episodes eval.gif=false threads=1"
read -r sigma range < <($bin/python -c "
import json, sys; c = json.load(open('$run/results.json'))['config']['env']
print(c['sensing_radius'], c['comm_range'])")
for m in 2 3 4 5 6 7 8; do
  # shellcheck disable=SC2086
  $bin/covrl-evaluate checkpoint="$run/checkpoints/last.pt" env.n_agents=$m $protocol \
    output="$run/on_M$m$tag"
  for b in greedy formation formation_tree; do
    [[ -f $out/${b}_M$m$tag/results.json ]] && continue
    # shellcheck disable=SC2086
    $bin/covrl-baseline baseline=$b env.n_agents=$m env.sensing_radius="$sigma" \
      env.comm_range="$range" $protocol hydra.run.dir="$out/${b}_M$m$tag"
  done
done
