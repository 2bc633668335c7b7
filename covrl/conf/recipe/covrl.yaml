# @package _global_
# The project's set-up: the paper's, plus two changes, each measured (docs/training.md):
# - one actor (and critic) shared by all agents: on a connected team the consensus maps are
#   the same map, so the agents move alike and keep their links; the weights do not depend on
#   N either;
# - the connectivity shield (covrl/envs/shield.py): only moves that cannot disconnect the team,
#   so xi = 100 by construction in the evaluation.
# The learning views and the team reward are options (env.view_radius, env.coarse_size,
# model.inputs, env.reward=team) that did not measure better on top of these two.
# Every override on the command line still applies on top.
recipe: covrl
env:
  shield: true
model:
  share_params: true
