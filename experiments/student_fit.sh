#!/usr/bin/env bash
# Journal note 72: how well the decentralised student fits its teachers, and what more fitting,
# DAgger rounds and a teacher that improves on the student itself do in closed loop.
# Two jobs at a time, one thread each; every step is skipped where its output exists.
#   bash experiments/student_fit.sh <out>
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: experiments/student_fit.sh <out>}
bin=${BIN:-.venv/bin}
mkdir -p "$out/fit"
fit() { "$bin/python" experiments/student_fit.py "$out/fit" "$@"; }
# the recipe student_soft_v1 at N4 sigma5 R5, seeds 0 and 1: its demonstrations (dagger/) and
# its validation score
for s in 0 1; do
  [ -f "$out/spec_seed$s/results.json" ] || "$bin/covrl-train" recipe=student_soft_v1 \
    env.n_agents=4 env.sensing_radius=5 env.comm_range=5 train.seed=$s eval.seed=2000 \
    eval.episodes=50 eval.gif=false threads=1 logger=csv hydra.run.dir="$out/spec_seed$s" &
done
wait
rounds() { echo --rounds "$out/spec_seed$1/dagger" "$out/spec_seed$((1 - $1))/dagger"; }
soft=(--temperature 0.05 --every 100 model.no_reversal=true)
# greedy's own demonstrations, fitted for 800 steps; the rollout teacher's, likewise
[ -f "$out/fit/greedy_800.json" ] || fit --teacher greedy --train-rounds 4 --steps 800 \
  --every 100 --score-at 200 400 --rule --name greedy_800 &
[ -f "$out/fit/rollout_800.json" ] || fit $(rounds 0) "${soft[@]}" --steps 800 \
  --score-at 100 200 400 --name rollout_800 &
wait
# 300 steps, scored after 100 and 200 too, sampled moves beside the most likely
[ -f "$out/fit/rollout_300.json" ] || fit $(rounds 0) "${soft[@]}" --steps 300 --score-at 100 200 \
  --name rollout_300
# 200 steps, then 3 DAgger rounds labelled by the rollout teacher on its hand-written bases
for s in 0 1; do
  [ -f "$out/fit/rollout_dagger_seed$s.json" ] || fit $(rounds $s) "${soft[@]}" --steps 200 \
    --dagger 3 --dagger-steps 200 --name rollout_dagger_seed$s &
done
wait
# from the same 200-step students, 2 rounds labelled by the teacher on the student itself
for s in 0 1; do
  [ -f "$out/fit/improve_seed$s.json" ] || fit $(rounds $s) "${soft[@]}" --steps 0 \
    --init "$out/fit/rollout_dagger_seed${s}_actor_200.pt" --dagger 2 --dagger-steps 200 \
    --label-every 2 --improve-student --horizon 15 --name improve_seed$s &
done
wait
# the specialists + 400 PPO episodes with selection, then their sampled moves. They learnt at
# the paper's lr 1e-3: they were run with train.lr=0.0001, which the resumed checkpoint's
# optimiser overrode until note 73 fixed it, so the option is left out here to rerun them
for s in 0 1; do
  [ -f "$out/ppo_seed$s/results.json" ] || "$bin/covrl-train" recipe=student_soft_v1 \
    env.n_agents=4 env.sensing_radius=5 env.comm_range=5 train.seed=$s \
    train.resume="$out/spec_seed$s/checkpoints/last.pt" train.episodes=400 \
    train.entropy_coef=0.001 train.critic_only_iterations=2 train.select_every=5 \
    eval.seed=2000 eval.episodes=50 eval.gif=false threads=1 logger=csv \
    hydra.run.dir="$out/ppo_seed$s" &
done
wait
for s in 0 1; do
  [ -f "$out/ppo_seed$s/sampled/evaluation.json" ] || "$bin/covrl-evaluate" \
    checkpoint="$out/ppo_seed$s/checkpoints/last.pt" eval.sample=true eval.seed=2000 \
    eval.episodes=50 eval.gif=false output="$out/ppo_seed$s/sampled" &
done
wait
