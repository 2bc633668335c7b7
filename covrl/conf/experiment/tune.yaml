# @package _global_
# PPO tuned, not guessed: an Optuna (TPE) search over the PPO hyperparameters, maximising the
# evaluation's mean awareness. Needs the `tune` extra (pip install 'covrl[tune]').
#   covrl-train -m experiment=tune recipe=shield_shared_v1 env.n_agents=4 env.comm_range=5 threads=1
#   covrl-train -m experiment=tune hydra.sweeper.n_trials=60 hydra/launcher=local
# Tune on configurations outside Table I and check the result on others. Each search is a new
# study in its own dir (optimization_results.yaml there holds the best parameters). A trial's
# dir is named by its parameters, so the same command with the same hydra.sweep.dir resumes a
# search cut short: the seeded sampler proposes the same trials again, the finished ones return
# their results.json and the interrupted one resumes from its checkpoint (experiments/tune.sh).
defaults:
  - override /hydra/sweeper: optuna

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/tune/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: lr${train.lr}_epochs${train.epochs}_ent${train.entropy_coef}_mb${train.minibatch_size}_lmbda${train.lmbda}_clip${train.clip_epsilon}_vnorm${train.value_norm}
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
