# Head for the largest awareness deficit of the own map, discounted by distance, never
# disconnecting a connected team (covrl/baselines/greedy.py).
defaults:
  - greedy_schema
  - _self_
name: greedy
gamma: 0.7                # score of a cell: (1 - Z) * gamma ** (Manhattan distance in cells)
