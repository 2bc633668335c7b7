# @package _global_
# Frozen (was `recipe=covrl` with algo=mappo, revisions 617dd14..072a126).
# recipe=tree_residual_ippo_v1 with MAPPO's centralised critic on the env's global state (all
# positions and the team's map, model.critic_state). MAPPO only. The project's best learned
# method until journal note 75, when recipe=covrl moved to student_ppo_v1.
defaults:
  - tree_residual_ippo_v1
  - override /algo: mappo
  - _self_
recipe: tree_residual_mappo_v1
recipe_algo: mappo
model:
  critic_state: true
