# covrl-evaluate checkpoint=<path>: re-score a saved policy (Table I metrics) without training.
defaults:
  - evaluate_schema
  - eval: default
  - _self_

checkpoint: ???           # a checkpoint written by covrl-train (checkpoints/last.pt); pretrained: the shipped policy
output: null              # folder for evaluation.json; null: the run dir of the checkpoint (pretrained: hydra's run dir)
# env.<key>=<value> overrides the checkpoint's env, e.g. env.n_agents=6 (train on N, run on M)

hydra:
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d}/${now:%H-%M-%S}
  job:
    chdir: false
