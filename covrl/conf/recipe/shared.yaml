# @package _global_
# The project's first set-up (called recipe=covrl before revision 617dd14; the runs it made for Table I,
# the robustness, generalisation and obstacle scenarios are labelled `shared`): the paper's,
# plus two changes, each measured (docs/training.md):
# - one actor (and critic) shared by all agents: on a connected team the consensus maps are
#   the same map, so the agents move alike and keep their links; the weights do not depend on
#   N either;
# - the connectivity shield (covrl/envs/shield.py): only moves that cannot disconnect the team,
#   so xi = 100 by construction in the evaluation.
# Every override on the command line still applies on top.
recipe: shared
env:
  shield: true
model:
  share_params: true
