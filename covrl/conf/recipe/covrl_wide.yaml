# @package _global_
# recipe=covrl_local with the paper's 256-256 network: what recipe=covrl was until it took 64-64
# (docs/training.md, "A narrower network"). The Table I runs labelled covrl_wide were made
# with it (as recipe=covrl; relabelled, every other value unchanged).
defaults:
  - covrl_local
  - _self_
recipe: covrl_wide
model:
  num_cells: [256, 256]
