#!/usr/bin/env bash
# Table I again (`make table1`): the six baselines on the twelve configurations, then the
# recipes x IPPO/MAPPO x the twelve configurations, one training seed at a time (every cell
# gets seed 0 before any gets seed 1, so a sweep cut short is still a whole table), then the
# report. Resumable at any point: a finished run (results.json) is skipped and an interrupted
# one resumes from its checkpoint, also on a fresh machine for the runs committed under
# docs/results/runs/ (below). Spread it over machines with RECIPES / SEEDS and merge by
# giving covrl-report every folder.
#   bash experiments/table1.sh                      # recipe=paper and recipe=covrl, seeds 0 1 2
#   RECIPES=shared bash experiments/table1.sh       # the former recipe=covrl: its 72 runs are
#                                                   # committed, so this finds them done
#   RECIPES=covrl SEEDS="1 2" bash experiments/table1.sh
#   JOBS=1 bash experiments/table1.sh               # one run at a time (default: 2, one a core)
set -euo pipefail
cd "$(dirname "$0")/.."
recipes=${RECIPES:-paper covrl}
seeds=${SEEDS:-0 1 2}
jobs=${JOBS:-2}
bin=.venv/bin
# Runs finished on another machine and committed (docs/results/runs/table1*, by
# experiments/export_runs.py) count as done here: their results.json marks them finished.
for kept in docs/results/runs/table1/*/ docs/results/runs/table1_baselines/*/; do
  [ -f "$kept/results.json" ] || continue
  case "$kept" in *baselines*) into=multirun/baselines ;; *) into=multirun/table1 ;; esac
  name=$(basename "$kept")
  [ -f "$into/$name/results.json" ] || { mkdir -p "$into/$name" && cp "$kept"/* "$into/$name/"; }
done
$bin/covrl-baseline -m baseline=random,lawnmower,greedy,formation,formation_local,formation_tree \
  env.n_agents=2,4,6 \
  env.sensing_radius=5.0,7.0 env.comm_range=5.0,15.0 threads=1 eval.gif=false \
  hydra.sweep.dir=multirun/baselines hydra/launcher=local hydra.launcher.n_jobs="$jobs"
for seed in $seeds; do
  for recipe in $recipes; do
    $bin/covrl-train -m experiment=table1 recipe="$recipe" train.seed="$seed" \
      hydra/launcher=local hydra.launcher.n_jobs="$jobs" threads=1 logger=csv
  done
done
$bin/covrl-report multirun/table1 multirun/baselines --out docs/results
# then, to keep the runs: experiments/export_runs.py multirun/table1 docs/results/runs/table1
# --curves, and multirun/baselines docs/results/runs/table1_baselines --curves
