# The decentralised student (covrl/learning/models/gnn.py): each agent's window and coarse
# map, its position and the task's sigma, R and grid, then `rounds` rounds of messages over
# the communication links; one network for every agent, its weights independent of N and
# of the grid. Needs env.view_radius > 0 and env.coarse_size > 0.
defaults:
  - gnn_schema
  - _self_
name: gnn
inputs: [local_view, coarse_view, position, alive]
num_cells: [128]          # the head's hidden layers, after message passing
activation: relu          # relu | tanh
share_params: true        # one network for every agent (model=gnn has no other way)
prior: null               # null: no hand-written controller (a baseline's name: a residual on it)
prior_logit: 3.0
no_reversal: false         # true: no undoing the own last move (unless the prior does; needs env.last_move)
critic_state: false       # true: MAPPO's critic reads the env's global state
rounds: 2                 # message-passing rounds a step = communication rounds a step
hidden: 128               # each agent's state and message width
