#!/usr/bin/env bash
# Table I again (`make table1`): every baseline on the twelve configurations, then the
# frozen recipes x the twelve configurations (recipe=paper with IPPO and MAPPO, a recipe that
# pins its algorithm with that one), the seeds of a cell trained side by side in one process
# (train.seeds: each seed's run in <cell>/seed<s>/, as its single-seed run), then the report.
# Resumable at any point: a finished run (results.json) is skipped and an interrupted one
# resumes from its checkpoint, also on a fresh machine for the runs committed under
# docs/results/runs/ (below).
# Spread it over machines with RECIPES / SEEDS and merge by giving covrl-report every folder.
#   bash experiments/table1.sh                                  # paper, tree_residual_*_v1, seeds 0 1 2
#   RECIPES=shield_shared_v1 bash experiments/table1.sh        # committed: finds its 72 runs done
#   RECIPES=tree_residual_mappo_v1 SEEDS="1 2" bash experiments/table1.sh
#   JOBS=1 bash experiments/table1.sh                           # one run at a time (default: 2)
set -euo pipefail
cd "$(dirname "$0")/.."
recipes=${RECIPES:-paper tree_residual_ippo_v1 tree_residual_mappo_v1}
seeds=${SEEDS:-0 1 2}
jobs=${JOBS:-2}
bin=.venv/bin
# Runs finished on another machine and committed (docs/results/runs/table1*, by
# experiments/export_runs.py) count as done here: their results.json marks them finished. Their
# folders carry the recipe names of the day; a run is found under its frozen recipe's name.
frozen_name() {  # <algo>_<recipe then>_<config> -> <algo>_<frozen recipe>_<config>
  local algo=${1%%_*} rest=${1#*_}
  case "$rest" in
    covrl_local_*) echo "${algo}_local_residual_v1_${rest#covrl_local_}" ;;
    covrl_wide_*) echo "${algo}_local_residual_wide_v1_${rest#covrl_wide_}" ;;
    covrl_*) echo "${algo}_tree_residual_${algo}_v1_${rest#covrl_}" ;;
    shared_*) echo "${algo}_shield_shared_v1_${rest#shared_}" ;;
    residual_*) echo "${algo}_formation_residual_v1_${rest#residual_}" ;;
    *) echo "$1" ;;
  esac
}
# A trained run <cell>_seed<s> is found as <cell>/seed<s>/, where train.seeds writes it.
for kept in docs/results/runs/table1/*/ docs/results/runs/table1_baselines/*/; do
  [ -f "$kept/results.json" ] || continue
  case "$kept" in
    *baselines*) into=multirun/baselines; name=$(basename "$kept") ;;
    *) into=multirun/table1; name=$(frozen_name "$(basename "$kept")")
       name="${name%_seed*}/seed${name##*_seed}" ;;
  esac
  [ -f "$into/$name/results.json" ] || { mkdir -p "$into/$name" && cp "$kept"/* "$into/$name/"; }
done
# every registered baseline (covrl.baselines.BASELINES) but the upper references (the
# centralised teacher: minutes a decision; score it on its own, covrl-baseline baseline=teacher)
baselines=$($bin/python -c "from covrl.baselines import BASELINES; print(','.join(BASELINES))" \
  | tr , '\n' | while read -r b; do grep -q '^upper_reference: true' "covrl/conf/baseline/$b.yaml" \
  || echo "$b"; done | paste -sd, -)
$bin/covrl-baseline -m baseline="$baselines" env.n_agents=2,4,6 \
  env.sensing_radius=5.0,7.0 env.comm_range=5.0,15.0 threads=1 eval.gif=false \
  hydra.sweep.dir=multirun/baselines hydra/launcher=local hydra.launcher.n_jobs="$jobs"
seed_list="[$(echo $seeds | tr ' ' ,)]"
for recipe in $recipes; do
  # the algorithm a recipe pins (recipe_algo in its YAML), else both
  algos=$(sed -n 's/^recipe_algo: *//p' "covrl/conf/recipe/$recipe.yaml")
  $bin/covrl-train -m experiment=table1 recipe="$recipe" algo="${algos:-ippo,mappo}" \
    train.seeds="$seed_list" \
    'hydra.sweep.subdir=${algo.name}_${recipe}_N${env.n_agents}_s${env.sensing_radius}_R${env.comm_range}' \
    hydra/launcher=local hydra.launcher.n_jobs="$jobs" threads=1 logger=csv
done
$bin/covrl-report multirun/table1 multirun/baselines --out docs/results
# then, to keep the runs: experiments/export_runs.py multirun/table1 docs/results/runs/table1
# --curves, and multirun/baselines docs/results/runs/table1_baselines --curves
