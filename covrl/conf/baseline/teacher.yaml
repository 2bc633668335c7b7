# A centralised rollout teacher (covrl/baselines/teacher.py): at every step each base's joint
# move and every single-agent change of it, continued by that base for `horizon` steps on the
# exact step, the best first move taken. It reads the whole state: an upper reference, which
# the report keeps out of the best-baseline column.
defaults:
  - teacher_schema
  - _self_
name: teacher
horizon: 30
bases: [greedy, formation_tree]
upper_reference: true
momentum: 0.0             # score bonus per agent repeating its last move (needs env.last_move=true)
