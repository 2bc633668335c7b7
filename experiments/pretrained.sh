#!/usr/bin/env bash
# make pretrained: the policy shipped in the package (covrl/data/pretrained.pt), trained again
# from nothing: recipe=student_ppo_v1 at N4 sigma5 R5, train seed 1 (the better of two seeds
# on validation start states, journal note 73; the teacher's demonstrations are labelled in the
# run, then 400 PPO episodes: about 30 minutes on 2 cores), then exported in half precision with its score on the fixed case that the wheel check
# measures again. Resumable: a stopped run goes on from its last labelled round or checkpoint.
#   bash experiments/pretrained.sh [run dir]
set -euo pipefail
cd "$(dirname "$0")/.."
run=${1:-outputs/pretrained}
bin=${BIN:-.venv/bin}
"$bin/covrl-train" recipe=student_ppo_v1 env.n_agents=4 env.sensing_radius=5 \
  env.comm_range=5 train.seed=1 eval.seed=2000 eval.episodes=50 eval.gif=false threads=1 \
  logger=csv hydra.run.dir="$run"
"$bin/python" -c "
from pathlib import Path
from covrl.learning.pretrained import export
print(export(Path('$run/checkpoints/last.pt')))"
