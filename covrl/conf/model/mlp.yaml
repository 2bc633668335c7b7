# Section IV: two fully connected layers of 256 with ReLU, a 5-way softmax head.
defaults:
  - mlp_schema
  - _self_
name: mlp
inputs: [observation]     # keys under "agents", flattened and concatenated per agent
num_cells: [256, 256]
activation: relu          # relu | tanh
share_params: false       # false: one network per agent, as in the paper
prior: null               # a baseline (formation, greedy ...): a residual policy on its moves (reads what it reads); null: off
prior_logit: 3.0          # added to the logit of the prior's move (model.prior only)
no_reversal: false        # true: no undoing the own last move (with model.prior: unless the prior does; needs env.last_move)
critic_state: false       # true: MAPPO's critic reads the env's global state (all positions, the team's map) instead of every agent's inputs; IPPO's critic keeps its own
