# A connected row formation sweeping the domain in boustrophedon passes, every move checked
# by the connectivity shield (covrl/baselines/formation.py).
defaults:
  - formation_schema
  - _self_
name: formation
