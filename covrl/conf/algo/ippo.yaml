# Independent PPO: each agent's critic sees only its own observation (the paper's set-up).
defaults:
  - algo_schema
  - _self_
name: ippo
centralised_critic: false
