# @package _global_
# The project's set-up: recipe=covrl_local (the shield, one shared 64-64 actor, a residual on
# the one-hop formation sweep, the awareness reward, no undoing one's own last move) with four
# changes, each measured on its own (docs/training.md, "What the learning experiments found"):
# - the formation sweep kept over the tree of shortest paths to the leader, hop counts relayed
#   over the links (model.prior=formation_tree): no frozen or looping team where the one-hop
#   prior freezes or loops, still decentralised;
# - the actor scored on 20 validation start states every fifth iteration, the best kept
#   (train.select_every): at or above the last actor on eight rows of nine;
# - the PPO values of an Optuna search but its entropy bonus (12 epochs of minibatches of 500,
#   lr, GAE lambda, clip, no PopArt): above the best baseline on every row measured; lambda 0.95
#   or PopArt alone puts the team back on its prior at N = 4 sigma = 5 R = 5, and at PPO's
#   default epochs and minibatch the team stays on its prior at N = 2 sigma = 7 R = 15;
# - MAPPO's critic on the env's global state, all positions and the team's map
#   (model.critic_state): level on average over seven configurations (+0.013 at N = 2 sigma = 7
#   R = 15, -0.007 at N = 6 sigma = 7 R = 5), above the best baseline in all seven, and level
#   on Table I (-0.0018 over 24 runs, above the best baseline in 9 rows of 12 either way); its
#   first layer is N times narrower: a run at N >= 6 in less than half the time.
# Every override on the command line still applies on top.
defaults:
  - covrl_local
  - _self_
recipe: covrl
model:
  prior: formation_tree
  critic_state: true
train:
  select_every: 5
  lr: 0.0013
  epochs: 12
  minibatch_size: 500
  lmbda: 0.81
  clip_epsilon: 0.235
  value_norm: false
