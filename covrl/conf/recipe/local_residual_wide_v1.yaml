# @package _global_
# Frozen (was `recipe=covrl_wide`). recipe=local_residual_v1 with the paper's 256-256 network.
# Its committed Table I runs predate formation_local's escape (f2ba85b), as local_residual_v1's.
defaults:
  - local_residual_v1
  - _self_
recipe: local_residual_wide_v1
model:
  num_cells: [256, 256]
