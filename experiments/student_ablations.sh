#!/usr/bin/env bash
# Journal note 76's missing cells: recipe=student_ppo_v1 (cloning, then PPO) with one change at
# a time, at N4 sigma5 R5, seeds 0 and 1, scored on the validation start states (eval seed
# 2000, 50 episodes: the training's own evaluation) and then on the test start states
# (eval=test) under <out>/test. The unchanged recipe's cell is note 73's scratch_seed0/1
# (docs/results/runs/student_ppo/, .../student_ppo_test/).
#   nomp:      no message passing (model.rounds=0)
#   onebase:   a weaker teacher: the rollout teacher on greedy alone (train.teacher_bases=[greedy])
#   dagger:    DAgger in place of cloning: rounds 1 and 2 driven by the student with chance
#              1 - 0.5^k (train.dagger_beta=0.5), the same 48 episodes
# Two jobs at a time, one thread each (about 30 minutes a training); every step is skipped
# where its output exists, an interrupted training resumes.
#   bash experiments/student_ablations.sh <out>
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: experiments/student_ablations.sh <out>}
bin=${BIN:-.venv/bin}
mkdir -p "$out"
declare -A change=([nomp]="model.rounds=0" [onebase]="train.teacher_bases=[greedy]"
                   [dagger]="train.dagger_beta=0.5")
cells=${CELLS:-nomp onebase dagger}
for cell in $cells; do
  for s in 0 1; do
    run=$out/${cell}_seed$s
    # shellcheck disable=SC2086
    [ -f "$run/results.json" ] || "$bin/covrl-train" recipe=student_ppo_v1 ${change[$cell]} \
      env.n_agents=4 env.sensing_radius=5 env.comm_range=5 train.seed=$s eval.seed=2000 \
      eval.episodes=50 eval.gif=false threads=1 logger=csv hydra.run.dir="$run" \
      > "$run.log" 2>&1 &
  done
  wait
done
for cell in $cells; do
  for s in 0 1; do
    [ -f "$out/test/${cell}_seed$s/evaluation.json" ] || "$bin/covrl-evaluate" \
      checkpoint="$out/${cell}_seed$s/checkpoints/last.pt" eval=test \
      output="$out/test/${cell}_seed$s" threads=1 > /dev/null
  done
done
