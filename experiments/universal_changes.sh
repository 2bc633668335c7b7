#!/usr/bin/env bash
# Before a student_universal_ppo_v2: recipe=student_universal_ppo_v1 with one change at a time,
# train seed SEED (0), scored with experiments/universal_eval.sh on the validation start states
# (eval seed 2000) under <out>/validation, labelled <cell>_seed<SEED>. The unchanged recipe's
# cell is the v1 run of the same seed (docs/results/runs/student_universal/).
#   select:  the actor kept by selection over the eight configurations, scored after every
#            16th iteration (twice a configuration) on 10 validation start states of each
#            (train.select_every=16 train.select_episodes=10; 8 scores, 640 episodes of
#            compute that is not training)
#   ppo:     twice the PPO episodes, 480 a configuration (train.episodes=3840; 4,096 in all)
#   mixed:   every configuration in every iteration, 2 of its 16 episodes in each, and each
#            minibatch step the mean of the eight configurations' losses
#            (train.mixed_configs=true)
#   dagger3: a third imitation round of 16 teacher-driven episodes a configuration
#            (train.dagger_iterations=3; 384 DAgger episodes, 2,304 in all)
#   mixsel:  mixed and select together (note 79's two gains: the maps and the R = 5 rows)
#   teams:   mixsel, and PPO (not the teacher) in eight larger configurations too, which no
#            teacher labels (train.ppo_configs): N 8 and 12 on 30x30, N 4 and 8 on 60x60,
#            each at sigma5 R5 and at sigma7 R15; one env of each of the sixteen
#            configurations an iteration, the same 1,920 PPO episodes; against mixsel
# ROUNDS=<a v1 run, or a cell's run, of the same seed>/dagger reuses that run's two
# teacher-driven rounds, which this seed's run would label the same (train.dagger_data checks
# it), so only what a cell changes is new compute. One job a cell, THREADS threads each (1);
# every step is skipped where its output exists, an interrupted training resumes.
#   SEED=0 ROUNDS=<v1 run>/dagger CELLS="select ppo" bash experiments/universal_changes.sh <out>
#   SEED=0 ROUNDS=<out>/mixsel_seed0/dagger CELLS=teams bash experiments/universal_changes.sh <out>
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: experiments/universal_changes.sh <out>}
bin=${BIN:-.venv/bin}
seed=${SEED:-0}
rounds=${ROUNDS:+train.dagger_data=[$ROUNDS]}
mkdir -p "$out"
declare -A change=([select]="train.select_every=16 train.select_episodes=10"
                   [ppo]="train.episodes=3840" [mixed]="train.mixed_configs=true"
                   [dagger3]="train.dagger_iterations=3")
change[mixsel]="${change[mixed]} ${change[select]}"
larger=""
for team in 8:30 12:30 4:60 8:60; do  # agents:grid side
  for task in sensing_radius:5,comm_range:5 sensing_radius:7,comm_range:15; do
    larger+=",{n_agents:${team%:*},$task,grid_size:[${team#*:},${team#*:}]}"
  done
done
change[teams]="${change[mixsel]} train.ppo_configs=[${larger#,}]"
cells=${CELLS:-select mixed ppo dagger3}
for cell in $cells; do
  run=$out/${cell}_seed$seed
  mkdir -p "$run"
  # shellcheck disable=SC2086
  { [ -f "$run/results.json" ] || "$bin/covrl-train" recipe=student_universal_ppo_v1 \
      ${change[$cell]} $rounds train.seed="$seed" eval.seed=2000 eval.episodes=50 \
      eval.gif=false threads="${THREADS:-1}" logger=csv hydra.run.dir="$run" > "$run.log" 2>&1
    BASELINES=0 bash experiments/universal_eval.sh "$out/validation" "${cell}_seed$seed=$run"
  } &
done
wait
