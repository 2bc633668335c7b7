# @package _global_
# Frozen (was `recipe=covrl` with algo=ippo, revisions 617dd14..072a126). Ingredients: shield +
# shared 64-64 actor + the awareness reward + a hand-written prior that picks the moves: the
# formation sweep kept over the tree of shortest paths to the leader (baseline=formation_tree,
# hop counts relayed over the links: decentralised), PPO's logits added to +3 on its move;
# no undoing one's own last move; the actor scored on 20 validation start states every fifth
# iteration and the best kept; PPO values from an Optuna search. Independent critics: IPPO only.
defaults:
  - local_residual_v1
  - override /algo: ippo
  - _self_
recipe: tree_residual_ippo_v1
recipe_algo: ippo
model:
  prior: formation_tree
train:
  select_every: 5
  lr: 0.0013
  epochs: 12
  minibatch_size: 500
  lmbda: 0.81
  clip_epsilon: 0.235
  value_norm: false
