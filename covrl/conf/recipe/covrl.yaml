# @package _global_
# The project's set-up (docs/training.md has the ablation behind each choice):
# - one actor shared by all agents: sharing is what made the paper's set-up keep its team
#   together (identical maps give identical moves), and it makes the weights independent of N;
# - the connectivity shield (covrl/envs/shield.py): only moves that cannot disconnect the team;
# - the team reward: (8a), (8b) on what the connected component knows;
# - an agent-centred view and a coarse view of the own map with the linked team-mates in them,
#   instead of the flat 902-input map (covrl/envs/views.py).
# Every override on the command line still applies on top.
recipe: covrl
env:
  shield: true
  reward: team
  view_radius: 8
  coarse_size: 6
model:
  inputs: [local_view, coarse_view]
  share_params: true
