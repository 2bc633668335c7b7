defaults:
  - train_schema
  - _self_

episodes: 500             # total frames = episodes * env.max_steps (the paper: 500)
num_envs: 10              # parallel envs; one iteration = one episode in each
collectors: 1             # who steps the envs: 1, this process; K > 1, K workers of num_envs / K envs each (docs/cluster.md)
collector_backend: process  # the workers (collectors > 1): process (on this machine) or ray (the Ray cluster RAY_ADDRESS names, else a local one; the ray extra)
lr: 0.001                 # the paper's learning rate
seed: 0
seeds: []                 # [0, 1, 2]: those seeds trained side by side in this process, each a run of its own in the run dir's seed<s>/ (train.seed unused); []: one run, of train.seed
gamma: 0.99
lmbda: 0.95               # GAE lambda
clip_epsilon: 0.2
entropy_coef: 0.01
critic_coef: 1.0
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
critic_only_iterations: 5 # with model.prior or DAgger: the first PPO iterations train the critic only (the actor starts as its prior, or as DAgger left it)
# DAgger before PPO (covrl/learning/imitation.py): each round one episode in each of num_envs envs, every state labelled by the centralised teacher
dagger_iterations: 0      # rounds; 0: no imitation
dagger_beta: 0.5          # round k: the teacher drives a step with chance dagger_beta ** k (round 0: its demonstrations)
dagger_label_every: 1     # the teacher labels (and may drive) every this many steps; the student drives the others
dagger_epochs: 4          # passes over all labelled states after each round
dagger_temperature: 0.0   # 0: learn the teacher's move; > 0: a soft target, softmax of the teacher's scores of each agent's moves over this (mean Z summed over the look-ahead)
dagger_symmetries: false  # true: learn each minibatch turned by a random symmetry of the grid (mirrors; quarter turns on a square grid)
configs: []               # several tasks: env overrides, e.g. [{n_agents: 2, sensing_radius: 7}, {obstacles: warehouse}] (model=gnn): DAgger labels in each, PPO iteration i collects in task i mod K; []: the run's env
ppo_configs: []           # with configs and PPO: more tasks (env overrides) that PPO collects in and selection scores but no teacher labels, e.g. larger teams, whose labelling costs the most
mixed_configs: false      # with configs and PPO: each iteration collects num_envs / K episodes in every configuration and each minibatch step averages the K losses on one minibatch of each; false: iteration i collects num_envs in task i mod K
dagger_data: []           # runs' dagger/ folders: their saved rounds, in order, are taken in place of labelling new ones
teacher: rollout          # who labels: rollout (the centralised rollout teacher, below) or a baseline's name (an ablation of the teacher's quality)
teacher_horizon: 30       # the teacher's look-ahead, steps (baseline=teacher's horizon)
teacher_bases: [greedy, formation_tree]  # the controllers it improves on (baseline=teacher's bases); student: the student itself, as it acts
teacher_momentum: 0.0     # the teacher's score bonus per agent repeating its last move (baseline=teacher's momentum; needs env.last_move=true)
