# @package _global_
# PPO tuned, not guessed: an Optuna (TPE) search over the PPO hyperparameters, maximising the
# evaluation's mean awareness. Needs the `tune` extra (pip install 'covrl[tune]').
#   covrl-train -m experiment=tune recipe=shared env.n_agents=4 env.comm_range=5 threads=1
#   covrl-train -m experiment=tune hydra.sweeper.n_trials=60 hydra/launcher=local
# Tune on configurations outside Table I and check the result on others. Each search is a new
# study in its own dir (optimization_results.yaml there holds the best parameters).
defaults:
  - override /hydra/sweeper: optuna

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/tune/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: trial${hydra.job.num}
  sweeper:
    direction: maximize
    study_name: covrl_ppo
    n_trials: 30
    n_jobs: 1
    sampler:
      seed: 0
    params:
      train.lr: tag(log, interval(0.0001, 0.003))
      train.epochs: range(2, 12)
      train.entropy_coef: tag(log, interval(0.001, 0.1))
      train.minibatch_size: choice(500, 1000, 2500)
      train.lmbda: interval(0.8, 1.0)
      train.clip_epsilon: interval(0.1, 0.3)
      train.value_norm: choice(true, false)
