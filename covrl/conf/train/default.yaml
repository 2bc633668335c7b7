defaults:
  - train_schema
  - _self_

episodes: 500             # total frames = episodes * env.max_steps (the paper: 500)
num_envs: 10              # parallel envs; one iteration = one episode in each
lr: 0.001                 # the paper's learning rate
lr_final: null            # null: constant; else lr falls linearly to this by the last iteration
seed: 0
gamma: 0.99
lmbda: 0.95               # GAE lambda
clip_epsilon: 0.2
entropy_coef: 0.01
entropy_coef_final: null  # null: constant; else entropy_coef falls linearly to this by the last iteration
explorers: all            # all: every agent samples its move in training; one: one agent of each env, the others take their most likely move
critic_coef: 1.0
prior_coef: 0.0           # with model.prior: weight of -log pi(prior's move) in the actor's loss
epochs: 4                 # PPO epochs per iteration
minibatch_size: 1000      # frames per minibatch
max_grad_norm: 1.0
reward_scale: 0.01        # rewards are multiplied by this for learning only (logs stay raw)
value_norm: true          # PopArt normalisation of the critic targets
select_every: 0           # 0: the run's policy is its last actor; else the actor is scored on validation start states every this many iterations (and after the last) and the best is kept
select_episodes: 20       # validation start states (episodes) of each score
select_seed: 3000         # their seed, distinct from eval.seed
checkpoint_every: 5       # iterations between checkpoints (also one at the end and on Ctrl-C)
resume: null              # path of a checkpoint to continue from
warm_start: null          # null, or a baseline (greedy, formation ...) whose moves the actor clones first
warm_start_episodes: 50   # the controller's episodes to clone
warm_start_epochs: 10     # passes over them (minibatch_size frames at lr)
warm_start_rounds: 3      # DAgger rounds: 1 is behaviour cloning; then the actor drives
warm_start_critic_iterations: 5  # first PPO iterations after a warm start (or with model.prior): critic only
