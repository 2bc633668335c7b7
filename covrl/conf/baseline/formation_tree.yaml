# The formation sweep over the tree of shortest paths to the leader: each follower places its
# slot from its parent, a linked team-mate one hop nearer the leader, the hop counts relayed
# over the links (covrl/baselines/formation.py, TreeFormationBaseline).
defaults:
  - formation_tree_schema
  - _self_
name: formation_tree
