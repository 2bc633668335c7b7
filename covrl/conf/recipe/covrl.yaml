# @package _global_
# An alias for the project's current best recipe: results record the frozen name it resolves
# to (results.json's config.recipe), never `covrl`.
defaults:
  - tree_residual_mappo_v1
  - _self_
