# @package _global_
# recipe=shared (the shield, one actor shared by all agents) plus four changes, each measured on
# its own (docs/training.md, "What the learning experiments found"); recipe=covrl is this with
# the tree prior, checkpoint selection and tuned PPO values, and this is what recipe=covrl was
# when it made the Table I runs labelled covrl_local:
# - a residual policy on the decentralised formation sweep (model.prior=formation_local): the
#   actor's logits plus model.prior_logit on the move that sweep takes, so training starts from
#   the strongest baseline and PPO learns where to leave it; each agent's prior reads its own
#   and its linked neighbours' positions only, so the team stays decentralised;
# - the awareness reward (env.reward=awareness): the own map's mean Z, what Table I measures;
# - no undoing one's own last move unless the prior does (model.no_reversal, with
#   env.last_move), against the two-step cycles of the argmax policy;
# - a narrower network, 64-64 instead of the paper's 256-256 (model.num_cells): as good within
#   the seed spread on five rows, and 1.5x faster to train; recipe=covrl_wide is the same
#   with 256-256.
# Every override on the command line still applies on top.
recipe: covrl_local
env:
  shield: true
  reward: awareness
  last_move: true
model:
  share_params: true
  prior: formation_local
  no_reversal: true
  num_cells: [64, 64]
