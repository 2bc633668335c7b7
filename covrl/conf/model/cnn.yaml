# An agent-centred convolutional encoder: the local view (own Z around the agent, the edge of
# D, linked team-mates) through 3x3 convolutions, then with the coarse view of the whole map
# into an MLP. Needs the views: env.view_radius > 0 and env.coarse_size > 0, e.g.
#   covrl-train recipe=shared model=cnn env.view_radius=8 env.coarse_size=6
# Its weights do not depend on N or on the grid (with share_params=true).
defaults:
  - model_schema
  - _self_
inputs: [local_view, coarse_view]
conv: [16, 32, 32]        # channels; the first layer keeps the size, the others halve it
num_cells: [256]
activation: relu
share_params: false       # recipe=shared sets true
agent_index: 0            # K > 0: append each agent's index, one-hot over K >= N (a shared network can tell agents apart); 0: off
prior: null               # a baseline (formation, greedy ...): a residual policy on its moves (reads what it reads); null: off
prior_logit: 3.0          # added to the logit of the prior's move (model.prior only)
no_reversal: false        # model.prior only: no undoing the own last move unless the prior does (needs env.last_move)
input_norm: false         # model=mlp only: true normalises the MLP's inputs (not with conv)
critic_state: false       # true: MAPPO's critic reads the env's global state (all positions, the team's map) instead of every agent's inputs; IPPO's critic keeps its own
