defaults:
  - logger_schema
  - _self_
backend: tensorboard
