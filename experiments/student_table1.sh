#!/usr/bin/env bash
# Issue 39's Table I: recipe=student_ppo_v1 from nothing on the twelve configurations, each run
# scored by its training on the paper's protocol (eval seed 1000, 10 episodes) and, once
# finished, on the test start states (eval=test: seed 9000, 100 episodes); then every baseline
# on the test start states. JOBS runs at a time (default 2), one thread each, the cheapest rows
# first (the teacher's cost grows with N). Resumable: a finished run is skipped, a stopped one
# goes on from its checkpoint or its last labelled round.
#   bash experiments/student_table1.sh <out>                 # seeds 0 1 2
#   SEEDS=0 ROWS="N2s5R5 N6s7R15" bash experiments/student_table1.sh <out>
# Writes <out>/student_ppo_v1_<row>_seed<s>/ (the training), <out>/test/<that name>/ and
# <out>/test/baselines/<baseline>_<row>/. Export with experiments/export_runs.py into
# docs/results/runs/student_table1 and docs/results/runs/student_table1_test (what is there
# counts as done), then: covrl-report docs/results/runs/student_table1_test --evaluations
# --out docs/results/student_table1_test.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: experiments/student_table1.sh <out>}
bin=${BIN:-.venv/bin}
seeds=${SEEDS:-0 1 2}
rows=${ROWS:-N2s5R5 N2s5R15 N2s7R5 N2s7R15 N4s5R5 N4s5R15 N4s7R5 N4s7R15 N6s5R5 N6s5R15 N6s7R5 N6s7R15}
overrides() {  # N4s7R15 -> env.n_agents=4 env.sensing_radius=7 env.comm_range=15
  [[ $1 =~ ^N([0-9]+)s([0-9]+)R([0-9]+)$ ]] || { echo "bad row: $1" >&2; exit 2; }
  echo "env.n_agents=${BASH_REMATCH[1]} env.sensing_radius=${BASH_REMATCH[2]}" \
    "env.comm_range=${BASH_REMATCH[3]}"
}
one() {  # one <row> <seed>: train, then score on the test start states
  local run=student_ppo_v1_$1_seed$2
  # shellcheck disable=SC2046
  [ -f "$out/$run/results.json" ] || "$bin/covrl-train" recipe=student_ppo_v1 \
    $(overrides "$1") train.seed="$2" eval.gif=false threads=1 logger=csv \
    hydra.run.dir="$out/$run" > "$out/$run.log" 2>&1
  [ -f "$out/test/$run/evaluation.json" ] || "$bin/covrl-evaluate" \
    checkpoint="$out/$run/checkpoints/last.pt" eval=test output="$out/test/$run" \
    hydra.run.dir="$out/test/$run/hydra" threads=1 > "$out/test/$run.log" 2>&1
}
export -f one overrides
export out bin
mkdir -p "$out/test/baselines"
# runs finished on another machine and committed (experiments/export_runs.py) count as done
for kept in docs/results/runs/student_table1/*/; do
  [ -d "$kept" ] && [ ! -d "$out/$(basename "$kept")" ] && cp -r "$kept" "$out/"
done
cp -rn docs/results/runs/student_table1_test/. "$out/test/" 2> /dev/null || true
for s in $seeds; do for row in $rows; do echo "$row $s"; done; done \
  | xargs -P "${JOBS:-2}" -L 1 bash -c 'one "$0" "$1"'
# the baselines (no upper reference) on the same test start states
for row in $rows; do
  for b in random lawnmower greedy formation formation_local formation_tree; do
    dir=$out/test/baselines/${b}_$row
    # shellcheck disable=SC2046
    [ -f "$dir/results.json" ] || "$bin/covrl-baseline" baseline=$b $(overrides "$row") \
      eval=test threads=1 hydra.run.dir="$dir" > /dev/null 2>&1
  done
done
