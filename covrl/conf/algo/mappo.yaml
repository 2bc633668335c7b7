# MAPPO: the same decentralised actors; each critic sees every agent's observation.
defaults:
  - algo_schema
  - _self_
name: mappo
centralised_critic: true
