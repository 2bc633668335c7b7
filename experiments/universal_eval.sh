#!/usr/bin/env bash
# Policies and the baselines on the universal policy's tasks (issue 39's targets):
#   experiments/universal_eval.sh <out dir> <label>=<run dir> ...
# rows:  the twelve Table I rows (recipe=student_universal_v1 learns three of them,
#        student_universal_ppo_v1 six); 50 episodes
# maps:  warehouse (learnt by both), rooms (by student_universal_ppo_v1) and pillars (by
#        neither), at N4 sigma5 R15; 50 episodes
# failures: 1 and 2 of the agents failing at step 250, at N6 sigma7 R5; 50 episodes
# teams: M = 2, 4, 8, 12, 16 agents on 30x30 and 4, 8, 16 on 60x60, at sigma5 R5; 20 episodes
# on the validation start states (eval seed 2000); SEED=9000 EPISODES=100 gives the test
# start states, 100 episodes everywhere (then <out dir> must be a test folder, e.g.
# .../universal_test). Writes <out>/<label>_<task>/evaluation.json for each policy and
# <out>/baselines/<baseline>_<task>/results.json (greedy and the formation sweeps on every
# task; formation_local and lawnmower too on rows, maps and failures). Anything already scored is
# skipped, so it resumes. BASELINES=0 scores the policies only (e.g. two of these side by side,
# one a policy, and one more for the baselines); TASKS="N4s5R5 rooms_N4s5R15" only those tasks.
set -euo pipefail
out=$1
shift
bin=${BIN:-.venv/bin}
seed=${SEED:-2000}
declare -A tasks=()
for n in 2 4 6; do for sigma in 5 7; do for r in 5 15; do
  tasks[N${n}s${sigma}R${r}]="env.n_agents=$n env.sensing_radius=$sigma env.comm_range=$r"
done; done; done
for map in warehouse rooms pillars; do
  tasks[${map}_N4s5R15]="env.n_agents=4 env.sensing_radius=5 env.comm_range=15 env.obstacles=$map"
done
for k in 1 2; do
  tasks[fail${k}_N6s7R5]="env.n_agents=6 env.sensing_radius=7 env.comm_range=5 eval.failures=$k"
done
for m in 2 4 8 12 16; do
  tasks[M${m}_30]="env.n_agents=$m env.sensing_radius=5 env.comm_range=5"
done
for m in 4 8 16; do
  tasks[M${m}_60]="env.n_agents=$m env.sensing_radius=5 env.comm_range=5 env.grid_size=[60,60]"
done
for task in ${TASKS:-$(printf '%s\n' "${!tasks[@]}" | sort)}; do
  if [[ $task == M* ]]; then
    episodes=${EPISODES:-20} baselines="greedy formation formation_tree"
  else
    episodes=${EPISODES:-50} baselines="greedy formation formation_local formation_tree lawnmower"
  fi
  protocol="eval.seed=$seed eval.episodes=$episodes eval.gif=false threads=1"
  for pair in "$@"; do
    run=${pair#*=} dir=$out/${pair%%=*}_$task
    [[ -f $dir/evaluation.json ]] && continue
    # shellcheck disable=SC2086
    $bin/covrl-evaluate checkpoint="$run/checkpoints/last.pt" ${tasks[$task]} $protocol \
      output="$dir" hydra.run.dir="$dir/hydra" > /dev/null
  done
  [[ ${BASELINES:-1} == 0 ]] && continue
  for b in $baselines; do
    dir=$out/baselines/${b}_$task
    [[ -f $dir/results.json ]] && continue
    # shellcheck disable=SC2086
    $bin/covrl-baseline baseline=$b ${tasks[$task]} $protocol hydra.run.dir="$dir" > /dev/null
  done
done
