# The paper preset (section IV, Table I; the domain size is the one docs/model.md fixes).
# The same values are the defaults of covrl.envs.params.CoverageParams (a test holds them equal).
defaults:
  - env_schema
  - _self_

n_agents: 4
grid_size: [30, 30]       # [W, H] cells
cell_size: 1.0            # mu, metres
sensing_radius: 5.0       # sigma, metres
comm_range: 15.0          # R, metres
alpha: 0.1
beta: 1.0
zeta0: 0.01
max_steps: 500
collision_resolution: true
collision_distance: null  # null: one cell (mu)
init: connected           # connected | uniform
consensus: neighbors      # neighbors (eq. 1, one hop a step) | component
h_A: 2.0
h_E: 10.0
h_T: 50
h_C: 0.5
h_D: 20.0
h_B: 1.0
h_S: 20.0                 # penalty magnitude; the paper prints -20, see docs/model.md
h_Z: 100.0                # weight of the awareness level (reward: awareness)
reward: paper             # paper (eq. 8) | awareness (h_Z * the own map's mean Z in place of (8a), (8b))
shield: false             # output ("agents", "action_mask"): moves that keep the team connected
view_radius: 0            # output ("agents", "local_view") of (2r+1)^2 cells; 0: off
coarse_size: 0            # output ("agents", "coarse_view") on size x size blocks; 0: off
last_move: false          # output ("agents", "last_move"): each agent's move of the previous step
obstacles: null           # null | a shipped map (pillars, rooms, warehouse) | a .npy / .png path: blocked cells
failure_prob: 0.0         # chance that an agent fails, per agent and step (0: agents never fail)
compile: auto             # torch.compile the step: auto (from 64 envs, and in training, with the rollout policy) | true | false
