#!/usr/bin/env bash
# An Optuna search (`experiment=tune`) into OUT, TRIALS (24) trainings run JOBS (2) at a time
# with one thread each. Resumable: the same command again replays the seeded sampler, whose
# finished trials (each in a dir named by its parameters) return their results.json at once,
# and the interrupted one resumes from its checkpoint; then the search goes on.
#   experiments/tune.sh OUT recipe=shield_shared_v1 env.n_agents=5 env.comm_range=6   # any overrides
#   TRIALS=40 experiments/tune.sh OUT ...
# The trials so far, best first: .venv/bin/python experiments/tune_results.py OUT
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(realpath -m "$1")
shift
mkdir -p "$out"
jobs=${JOBS:-2}
.venv/bin/covrl-train -m experiment=tune hydra/launcher=local hydra.launcher.n_jobs="$jobs" \
    hydra.sweeper.n_jobs="$jobs" hydra.sweeper.n_trials="${TRIALS:-24}" \
    hydra.sweep.dir="$out" threads=1 logger=csv eval.gif=false "$@"
