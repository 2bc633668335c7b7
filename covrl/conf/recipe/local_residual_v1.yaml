# @package _global_
# Frozen (was `recipe=covrl_local`). Ingredients: shield + shared 64-64 actor + the awareness
# reward + a hand-written prior that picks the moves: the decentralised one-hop formation sweep
# (baseline=formation_local; each agent reads its own and its linked neighbours' positions),
# PPO's logits added to model.prior_logit on its move; no undoing one's own last move unless
# the prior does (model.no_reversal, with env.last_move). Runs with either algo.
# Its committed Table I runs (revisions 3ced6ef, be4f4e6, e54573f) predate the escape that
# formation_local gained at f2ba85b (docs/journal/25-prior-escape.md): the config is the same,
# the prior's code is not, so a run of it today is not one more seed of those.
recipe: local_residual_v1
env:
  shield: true
  reward: awareness
  last_move: true
model:
  share_params: true
  prior: formation_local
  no_reversal: true
  num_cells: [64, 64]
