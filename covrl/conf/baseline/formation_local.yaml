# The formation sweep, decentralised: each follower places its slot from a linked team-mate
# instead of the leader (covrl/baselines/formation.py, LocalFormationBaseline).
defaults:
  - formation_local_schema
  - _self_
name: formation_local
