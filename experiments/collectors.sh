#!/usr/bin/env bash
# The paper recipe (IPPO, N4 sigma5 R15 as config.yaml sets it, 500 episodes, 10 envs)
# trained in one process, over 2 process workers and over 2 Ray actors, 3 seeds each, one run
# at a time (a run of 2 workers takes both cores): do the workers change what is learnt?
#   experiments/collectors.sh <out dir>
# Writes <out>/<collectors>_seed<s>/results.json; a finished run is skipped, so it resumes.
set -euo pipefail
out=$1
bin=${BIN:-.venv/bin}
for seed in 0 1 2; do
  for setting in "single:train.collectors=1" "process:train.collectors=2 train.collector_backend=process" \
                 "ray:train.collectors=2 train.collector_backend=ray"; do
    name=${setting%%:*}
    # shellcheck disable=SC2086
    "$bin/covrl-train" ${setting#*:} train.seed=$seed logger=csv eval.gif=false \
      hydra.run.dir="$out/${name}_seed$seed" > /dev/null 2>&1 || echo "failed: ${name}_seed$seed"
    echo "$(date +%T) ${name}_seed$seed"
  done
done
