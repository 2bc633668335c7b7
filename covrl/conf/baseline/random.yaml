# Uniform actions over north, south, east, west, hold.
defaults:
  - random_schema
  - _self_
name: random
seed: 0                   # seed of the controller's own generator (evaluations reproduce)
