# The test start states: 100 episodes from a seed no design choice was made on. Choose on
# eval seed 2000 (validation) or Table I's 1000; report finals with eval=test.
defaults:
  - default
  - _self_
episodes: 100
seed: 9000
gif: false
