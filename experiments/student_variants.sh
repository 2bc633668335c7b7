#!/usr/bin/env bash
# One change at a time to the decentralised student, each learning the same saved teacher
# demonstrations (no new labels), two data seeds a cell; scored on validation start states
# (eval seed 2000, 50 episodes), never on the test seed (journal note 66). Variants: hard
# (behaviour cloning), soft (soft labels, temperature $TAU, 0.1), last (reads its last move),
# soft_last, dagger (3 more rounds on the student's own states, one step in 4 labelled),
# last_nomp (last, no message passing: model.rounds=0), last_long (last, 12 passes a round),
# hard_sym, last_sym (hard, last, each minibatch turned by a symmetry of the grid),
# hard_nr, dagger_nr, soft_nr (hard, dagger, soft, under the rule model.no_reversal),
# hard_nr_long (hard_nr with 12 passes a round), soft_nr_nomp (soft_nr, no message passing),
# soft_nr_more (soft_nr on twice the demonstrations: seed s's and seed s + 2's, 6 rounds),
# soft_nr_last (soft_nr, reading its last move):
#   experiments/student_variants.sh <labels dir> <out dir> [variant ...]
# <labels dir>/demo_seed<s>/dagger holds the rounds of
#   covrl-train model=gnn env.view_radius=8 env.coarse_size=8 env.shield=true \
#     env.last_move=true env.sensing_radius=5 env.comm_range=5 train.num_envs=16 \
#     train.episodes=0 train.dagger_iterations=3 train.dagger_beta=1.0 train.dagger_epochs=1 \
#     train.seed=<s> hydra.run.dir=<labels dir>/demo_seed<s>
# (note 66 adds train.teacher_momentum=0.05 for the demonstrations of a teacher that keeps going)
# Runs two at a time; a finished run (its results.json) is skipped, so it resumes.
set -euo pipefail
labels=$1 out=$2
shift 2
variants=("${@:-hard last soft soft_last}")
bin=${BIN:-.venv/bin}
last="model.inputs=[local_view,coarse_view,position,alive,last_move]"
soft="train.dagger_temperature=${TAU:-0.1}"
declare -A extra=([hard]="" [last]="$last" [soft]="$soft" [soft_last]="$soft $last"
  [dagger]="train.dagger_iterations=6 train.dagger_beta=0.5 train.dagger_label_every=4"
  [last_nomp]="$last model.rounds=0" [last_long]="$last train.dagger_epochs=12"
  [hard_sym]="train.dagger_symmetries=true" [last_sym]="$last train.dagger_symmetries=true"
  [hard_nr]="model.no_reversal=true" [hard_nr_long]="model.no_reversal=true train.dagger_epochs=12"
  [soft_nr]="model.no_reversal=true $soft" [soft_nr_nomp]="model.no_reversal=true $soft model.rounds=0"
  [dagger_nr]="model.no_reversal=true train.dagger_iterations=6 train.dagger_beta=0.5 train.dagger_label_every=4"
  [soft_nr_more]="model.no_reversal=true $soft train.dagger_iterations=6"
  [soft_nr_last]="model.no_reversal=true $soft $last")
run() {  # variant seed
  local dir="$out/$1_seed$2"
  [[ -f $dir/results.json ]] && return
  local data="$labels/demo_seed$2/dagger"
  [[ $1 == *_more ]] && data="$data,$labels/demo_seed$(($2 + 2))/dagger"
  # shellcheck disable=SC2086
  $bin/covrl-train model=gnn env.view_radius=8 env.coarse_size=8 env.shield=true \
    env.last_move=true env.n_agents=4 env.sensing_radius=5 env.comm_range=5 \
    train.num_envs=16 train.episodes=0 train.dagger_iterations=3 train.dagger_beta=1.0 \
    train.dagger_data="[$data]" train.seed="$2" ${extra[$1]} \
    logger=csv threads=1 eval.seed=2000 eval.episodes=50 eval.gif=false \
    hydra.run.dir="$dir" > "$dir.log" 2>&1
}
mkdir -p "$out"
for v in ${variants[*]}; do
  run "$v" 0 &
  run "$v" 1 &
  wait
done
