# @package _global_
# Frozen. The paper's stated set-up, exactly: its observation (own position and own Z map),
# one MLP of 256-256 per agent, the reward of eq. (8), no shield, 500 episodes, lr 1e-3.
# The default; runs with algo=ippo (the paper's) or algo=mappo.
recipe: paper
