# Each agent sweeps its own strip of columns along a fixed closed tour (covrl/baselines/lawnmower.py).
defaults:
  - lawnmower_schema
  - _self_
name: lawnmower
