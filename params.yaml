# Every key, its meaning and default: docs/params.md (generated from the config dataclasses).
env:
  name: four_rooms
  layout_file: layouts/example.txt
  gamma: 0.9
  observations: true          # pixel tables and per-transition pixels in the log (the neural demons need them)
  # env.name: gym only (any deterministic, discrete-action Gymnasium world; see docs/worlds.md):
  id: MiniGrid-FourRooms-v0   # the Gymnasium id
  kwargs: {}                  # passed to gym.make
  seed: 0                     # the reset seed (fixes a procedurally generated layout)
  actions: []                 # the env's action indices kept (empty: all)
  max_states: 100000          # refuse more reachable states than this
  goal: agent_cell            # achieved goal: agent_cell (Minigrid) or module:function
  state_key: minigrid         # state identity: minigrid (its hash()) or module:function
generate:
  steps: 20000
  episode_length: 100
  seed: 0
horde:
  train_goal_fraction: 0.5
  demons: tabular
  updates: 1000000
  lr: 0.5
  seed: 1
  test_goals: 0               # test goals scored (0: every non-training state; k: a seeded sample of k)
  neural_updates: 5000
  neural_batch_size: 32
  neural_lr: 0.001
  neural_hidden: 128
  neural_loss: huber
  neural_target_update_every: 500
  device: cpu
  workers: 1                  # the Horde split by goal over Ray tasks (1: one process, no Ray)
matrix:
  rows: transitions           # distinct: a row per distinct (s, a) of the history (at most S x A rows)
factorise:
  rank: 7
regress:
  steps: 10000
  lr: 0.005
  batch_size: 20
  hidden: 128
  state_features: onehot
  goal_features: coords
  seed: 2
  device: cpu
  log_every: 100
  fused_adam: true
  compiled: true
evaluate:
  tau: 0.05
  figure_goals: 3
  device: cpu
bootstrap:
  steps: 10000
  batch_size: 16
  goal_batch: 1000
  lr: 0.001
  target_update_every: 0
  held_out_fraction: 0.25
  h: distance
  gamma_h: 0.9
  rank: 15
  hidden: 128
  state_features: onehot
  goal_features: onehot
  tau: 0.05
  seed: 3
  device: cpu
  log_every: 100
  compiled: true              # the updates as one numba kernel (false: autograd; the same rule to float rounding)
