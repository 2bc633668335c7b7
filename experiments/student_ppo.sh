#!/usr/bin/env bash
# Journal note 73: the PPO fine-tune of the decentralised student on the awareness reward
# (recipe=student_ppo_v1), against the same fine-tune on the paper's reward (note 72), then the
# recipe from nothing on a second row and a map, and the test start states, once.
# Two jobs at a time, one thread each; every step is skipped where its output exists.
#   bash experiments/student_ppo.sh <out>
# <out> is experiments/student_fit.sh's: its spec_seed* (student_soft_v1 at N4 sigma5 R5) and
# ppo_seed* (their fine-tune on the paper's reward) are the two cells this note starts from.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: experiments/student_ppo.sh <out>}
bin=${BIN:-.venv/bin}
common=(eval.gif=false threads=1 logger=csv)
validation=(eval.seed=2000 eval.episodes=50)
row5=(env.n_agents=4 env.sensing_radius=5 env.comm_range=5)
row7=(env.n_agents=4 env.sensing_radius=7 env.comm_range=5)
warehouse=(env.n_agents=4 env.sensing_radius=5 env.comm_range=15 env.obstacles=warehouse)
[ -f "$out/spec_seed1/results.json" ] || bash experiments/student_fit.sh "$out"
# the one change: the same fine-tune of the same students on the awareness reward, which is
# recipe=student_ppo_v1 resumed after its demonstrations
for s in 0 1; do
  [ -f "$out/aware_seed$s/results.json" ] || "$bin/covrl-train" recipe=student_ppo_v1 \
    "${row5[@]}" train.seed=$s train.resume="$out/spec_seed$s/checkpoints/last.pt" \
    "${validation[@]}" "${common[@]}" hydra.run.dir="$out/aware_seed$s" &
done
wait
# the recipe from nothing on a second row and on a map
scratch() {  # scratch <cell> <env overrides...>: the recipe from nothing, seeds 0 and 1
  local cell=$1 s
  shift
  for s in 0 1; do
    [ -f "$out/${cell}_seed$s/results.json" ] || "$bin/covrl-train" recipe=student_ppo_v1 \
      "$@" train.seed=$s "${validation[@]}" "${common[@]}" hydra.run.dir="$out/${cell}_seed$s" &
  done
  wait
}
scratch row7 "${row7[@]}"
scratch scratch "${row5[@]}"  # the first cell's recipe from nothing (seed 1: make pretrained)
scratch warehouse "${warehouse[@]}"
# the test start states (eval=test), once, after the recipe was frozen
for run in aware_seed{0,1} row7_seed{0,1} warehouse_seed{0,1} scratch_seed{0,1}; do
  [ -f "$out/test/$run/evaluation.json" ] || "$bin/covrl-evaluate" \
    checkpoint="$out/$run/checkpoints/last.pt" eval=test output="$out/test/$run" threads=1
done
# the paper's protocol (eval seed 1000, 10 episodes), where the centralised teacher was scored
for run in aware_seed0 aware_seed1 row7_seed0 row7_seed1; do
  [ -f "$out/paper_protocol/$run/evaluation.json" ] || "$bin/covrl-evaluate" \
    checkpoint="$out/$run/checkpoints/last.pt" eval.gif=false output="$out/paper_protocol/$run" \
    threads=1
done
# the sampled moves of the first cell, on validation
for run in aware_seed0 aware_seed1; do
  [ -f "$out/$run/sampled/evaluation.json" ] || "$bin/covrl-evaluate" \
    checkpoint="$out/$run/checkpoints/last.pt" eval.sample=true "${validation[@]}" \
    eval.gif=false output="$out/$run/sampled" threads=1
done
# the shipped policy (make pretrained: scratch_seed1) on other team sizes, the paper's protocol
for m in 2 6 8; do
  [ -f "$out/transfer/pretrained_M$m/evaluation.json" ] || "$bin/covrl-evaluate" \
    checkpoint=pretrained env.n_agents=$m eval.gif=false output="$out/transfer/pretrained_M$m" \
    threads=1
done
