#!/usr/bin/env bash
# A trained team on M = 2..8 agents at its own sigma and R, beside greedy and the formation
# sweeps at each M (the 10-episode protocol, eval seed 1000):
#   experiments/student_transfer.sh <run dir> <out dir>
# writes <run dir>/on_M<M>/evaluation.json and <out dir>/<baseline>_M<M>/results.json.
set -euo pipefail
run=$1 out=$2
bin=${BIN:-.venv/bin}
read -r sigma range < <($bin/python -c "
import json, sys; c = json.load(open('$run/results.json'))['config']['env']
print(c['sensing_radius'], c['comm_range'])")
for m in 2 3 4 5 6 7 8; do
  $bin/covrl-evaluate checkpoint="$run/checkpoints/last.pt" env.n_agents=$m eval.gif=false \
    threads=1 output="$run/on_M$m"
  for b in greedy formation formation_tree; do
    $bin/covrl-baseline baseline=$b env.n_agents=$m env.sensing_radius="$sigma" \
      env.comm_range="$range" eval.gif=false threads=1 hydra.run.dir="$out/${b}_M$m"
  done
done
