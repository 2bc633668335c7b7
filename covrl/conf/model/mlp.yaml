# Section IV: two fully connected layers of 256 with ReLU, a 5-way softmax head.
defaults:
  - model_schema
  - _self_
inputs: [observation]     # keys under "agents", flattened and concatenated per agent
conv: []                  # channels of 3x3 convolutions on map inputs (model=cnn); none here
num_cells: [256, 256]
activation: relu          # relu | tanh
share_params: false       # false: one network per agent, as in the paper
agent_index: 0            # K > 0: append each agent's index, one-hot over K >= N (a shared network can tell agents apart); 0: off
prior: null               # a baseline (formation, greedy ...): a residual policy on its moves (reads what it reads); null: off
prior_logit: 3.0          # added to the logit of the prior's move (model.prior only)
no_reversal: false        # model.prior only: no undoing the own last move unless the prior does (needs env.last_move)
input_norm: false         # true: each input feature less its running mean, over its running std (updated from each collected batch)
critic_state: false       # true: MAPPO's critic reads the env's global state (all positions, the team's map) instead of every agent's inputs; IPPO's critic keeps its own
