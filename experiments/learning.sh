#!/usr/bin/env bash
# The learning experiments of docs/training.md: each line of a plan is one covrl-train run
# (500 episodes, one thread), run JOBS (2) at a time. Resumable: a run dir that holds results.json
# is skipped, one that holds a checkpoint resumes.
#   experiments/learning.sh experiments/plans/<plan>.txt [OUT=multirun/learning]
#   JOBS=1 experiments/learning.sh experiments/plans/<plan>.txt
set -euo pipefail
cd "$(dirname "$0")/.."
plan=$1
out=${2:-multirun/learning}
mkdir -p "$out"
grep -v '^\s*#' "$plan" | grep -v '^\s*$' | while read -r name overrides; do
    echo "$name $overrides"
done | xargs -P "${JOBS:-2}" -L 1 bash -c '
    name=$0
    dir='"$out"'/$name
    [ -f "$dir/results.json" ] && { echo "done: $name"; exit 0; }
    mkdir -p "$dir"
    .venv/bin/covrl-train "$@" threads=1 logger=csv eval.gif=false hydra.run.dir="$dir" \
        > "$dir.log" 2>&1 && echo "finished: $name" || echo "FAILED: $name (see $dir.log)"
'
