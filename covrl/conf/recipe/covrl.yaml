# @package _global_
# An alias for the project's current best recipe: results record the frozen name it resolves
# to (results.json's config.recipe), never `covrl`. Since journal note 75: student_ppo_v1, the
# decentralised student (no hand-written controller at run time), above tree_residual_mappo_v1
# (which it pointed at before) on all twelve Table I rows.
defaults:
  - student_ppo_v1
  - _self_
