# Every key, its meaning and default: docs/params.md (generated from the config dataclasses).
# Paper-figure experiments (experiments/dvc.yaml). Lists are sweeps: one DVC cell per value.
fig5_rank:
  ranks: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
  envs: [four_rooms, one_room_7x7]
  layout_file: ../layouts/example.txt
  gamma: 0.9
  forms: [V, Q]
  lava_goals: false
  sparsity: 0.5
  seeds: 10
  method: als
  iterations: 50
  ridge: 0.05
  steps: 2000
  tau: 0.05
fig6_sparsity:
  sparsities: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]
  envs: [four_rooms, one_room_7x7]
  layout_file: ../layouts/example.txt
  gamma: 0.9
  forms: [V, Q]
  lava_goals: false
  rank: 7
  seeds: 10
  method: als
  iterations: 50
  ridge: 0.05
  steps: 2000
  tau: 0.05
fig4_factors:
  rank: 3
  goals: 5
  env: four_rooms
  layout_file: ../layouts/example.txt
  gamma: 0.9
fig7_interpolation:
  archs: [two_stream, partially_symmetric]
  env: four_rooms
  layout_file: ../layouts/example.txt
  gamma: 0.9
  lava_goals: false
  forms: [V, Q]
  samples: [100, 300, 1000, 3000, 10000, 30000]
  train_goal_fraction: 0.5
  rank: 7
  seeds: 10
  state_features: onehot
  goal_features: coords
  shared_features: observation
  lr: 0.005
  batch_size: 20
  hidden: 128
  tau: 0.05
fig8_extrapolation:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  env: four_rooms
  layout_file: ../layouts/example.txt
  gamma: 0.9
  lava_goals: false            # a LavaWorld's lava cells are no goals (rows of the data still)
  test_room: 3
  arch: partially_symmetric
  forms: [V]
  features: [observation, onehot]
  goal_set_features: onehot    # psi's input where goals are sets of states (a gym world); unused here
  rank: 7
  steps: 2000
  fine_tune_steps: 1000
  lr: 0.005
  fine_tune_lr: 0.0005
  batch_size: 20
  hidden: 128
  tau: 0.05
  figure_goals: 3
fig3_learning_curves:
  methods: [e2e_concat, e2e_dot, two_stage_dot]
  env: four_rooms
  layout_file: ../layouts/example.txt
  gamma: 0.9
  lava_goals: false
  forms: [V, Q]
  train_goal_fraction: 0.5
  rank: 7
  seeds: 10
  steps: 1000
  eval_every: 100
  state_features: onehot
  goal_features: coords
  lr: 0.005
  batch_size: 20
  hidden: 128
  tau: 0.05

# Experiments that build their own environment (stages/cell.py, report.py): LavaWorld and
# direct bootstrapping (section 5.3, supplement D). lava_fig3_learning_curves and lava_fig7_interpolation
# are the LavaWorld halves of fig3 and fig7 (make fig3_learning_curves runs both halves).
fig2_embeddings:
  env: one_room_7x7
  gamma: 0.9
  rank: 7
  perplexity: 5.0
  tsne_iterations: 2000
  tsne_seed: 0
fig13_completion:
  env: two_rooms_7x7
  layout_file: ../layouts/example.txt
  gamma: 0.9
  form: V
  lava_goals: false
  rank: 7
  sparsity: 0.5
  method: als
  iterations: 50
  ridge: 0.05
  steps: 2000
  seed: 0
  tau: 0.05
lava_fig3_learning_curves:
  env: two_rooms_7x7           # a built-in LavaWorld, or lava_file (file: a gridworld) with layout_file
  layout_file: ../layouts/example.txt   # relative to experiments/; read only for a file / lava_file world
  gamma: 0.9
  methods:
  - e2e_concat
  - e2e_dot
  - two_stage_dot
  forms:                       # every cell trains each form (a form column)
  - V
  - Q
  features: observation
  goal_set_features: onehot    # psi's input where goals are sets of states (a gym world); unused here
  lava_goals: false            # lava cells are neither training nor test goals
  train_goal_fraction: 0.5
  rank: 7
  seeds: 10
  steps: 1000                  # 10 seeds x 2 forms per cell: the figure within ~8 min of one core
  eval_every: 100
  lr: 0.005
  batch_size: 20
  hidden: 128
  tau: 0.05
lava_fig7_interpolation:
  env: one_room_7x7            # a built-in LavaWorld, or lava_file (file: a gridworld) with layout_file
  layout_file: ../layouts/example.txt   # relative to experiments/; read only for a file / lava_file world
  gamma: 0.9
  samples:
  - 100
  - 300
  - 1000
  - 3000
  - 10000
  - 20000                      # the paper's axis runs to 1e5; 2e4 keeps the figure within ~8 min of one core
  archs:                       # every cell trains each arch and form (arch and form columns)
  - two_stream
  - partially_symmetric
  forms:
  - V
  - Q
  features: observation
  goal_set_features: onehot    # psi's input where goals are sets of states (a gym world); unused here
  lava_goals: false            # lava cells are neither training nor test goals
  train_goal_fraction: 0.5
  rank: 7
  seeds: 10
  fine_tune_steps: 0
  lr: 0.005
  batch_size: 20
  hidden: 128
  tau: 0.05
fig9_horde:
  env: three_rooms_7x7
  goal_set_features: onehot    # psi's input where goals are sets of states (a gym world); unused here
  gamma: 0.9
  b1:
  - 1000
  - 3000
  - 10000
  - 30000
  - 100000
  episode_length: 100
  n_demons: 12
  test_goals: 25
  b2: 1000000
  horde_lr: 0.5
  rank: 6
  balance: true
  b3_min: 100
  b3_max: 10000
  b3_points: 5
  seeds: 3
  lr: 0.005
  batch_size: 20
  hidden: 128
  tau: 0.05
fig11_bootstrap:
  held_out_fractions:
  - 0.0
  - 0.25
  - 0.5
  - 0.75
  - 0.9
  seeds: 2
  layout: two_rooms_10x10
  goal_set_features: onehot    # psi's input where goals are sets of states (a gym world); unused here
  gamma: 0.9
  models:
  - da_shared
  - literal
  arch: two_stream
  h: distance
  rank: 7
  hidden: 128
  steps: 10000
  batch_size: 24
  goal_batch: 64
  lr: 0.001
  target_update_every: 0
  history_steps: 20000
  episode_length: 100
  tau: 0.05
  compiled: true
fig12_transfer:
  seeds:
  - 0
  - 1
  - 2
  - 3
  - 4
  env: three_rooms_7x7
  layout_file: ../layouts/example.txt
  gamma: 0.9
  form: V
  arch: partially_symmetric
  features: observation
  goal_set_features: onehot    # psi's input where goals are sets of states (a gym world); unused here
  lava_goals: false
  train_goal_fraction: 0.5
  rank: 15
  pretrain_steps: 10000
  max_samples: 100000
  points_per_decade: 2
  lr: 0.005
  transfer_lr: 0.0005
  batch_size: 20
  hidden: 128
  tau: 0.05
fig12_bootstrap:
  seeds:
  - 0
  - 1
  - 2
  layout: three_rooms_7x7
  goal_set_features: onehot    # psi's input where goals are sets of states (a gym world); unused here
  gamma: 0.9
  train_goal_fraction: 0.5
  arch: two_stream
  h: distance
  rank: 15
  hidden: 128
  pretrain_steps: 10000
  max_samples: 100000
  points_per_decade: 2
  batch_size: 16
  goal_batch: 1000
  lr: 0.001
  target_update_every: 0
  history_steps: 20000
  episode_length: 100
  tau: 0.05
figD_embeddings:
  runs:
  - four_rooms_8x8-ds_shared
  - four_rooms_8x8-da_shared
  - four_rooms_8x8-ds_unshared
  - four_rooms_8x8-da_unshared
  - four_rooms_8x8-q
  - lava_2x10-ds_shared
  - lava_2x10-da_shared
  - lava_2x10-ds_unshared
  - lava_2x10-da_unshared
  - lava_2x10-q
  - lava_2x10_portal-ds_shared
  - lava_2x10_portal-da_shared
  - open_grid_8x8-ds_shared
  seeds: 2
  gamma: 0.9
  rank: 7
  hidden: 128
  steps: 10000
  eval_every: 1000
  batch_size: 8
  goal_batch: 64
  lr: 0.003
  target_update_every: 100   # a target network (the paper states none; docs/results.md, figD_embeddings)
  history_steps: 20000
  episode_length: 100
  grid_features: onehot
  goal_set_features: onehot    # psi's input where goals are sets of states (a gym world); unused here
  inputs: standardised
  lr_decay_from: 0.5
  lr_final: 0.1
  lava_goals: false
  tau: 0.05
# The field's baselines beside the UVFA (uvfa.experiments.baselines): HER and goal-conditioned DQN
# (Stable-Baselines3) against Algorithm 1 and direct bootstrapping, exact policy quality against steps.
baselines:
  runs:
  - four_rooms-uvfa_horde
  - four_rooms-uvfa_bootstrap
  - four_rooms-her_dqn
  - four_rooms-her_dqn_stock
  - four_rooms-dqn_goal
  - two_rooms_10x10-uvfa_horde
  - two_rooms_10x10-uvfa_bootstrap
  - two_rooms_10x10-her_dqn
  - two_rooms_10x10-her_dqn_stock
  - two_rooms_10x10-dqn_goal
  - minigrid_fourrooms-uvfa_horde
  - minigrid_fourrooms-uvfa_bootstrap
  - minigrid_fourrooms-her_dqn
  - minigrid_fourrooms-her_dqn_stock
  - minigrid_fourrooms-dqn_goal
  seeds: [0, 1, 2, 3, 4]
  steps: [1000, 3162, 10000, 31623, 100000]
  gamma: 0.9
  train_goal_fraction: 0.75
  episode_length: 100
  state_features: onehot
  goal_features: coords
  tau: 0.05
  horde_updates: 10000000
  horde_lr: 0.5
  rank: 7
  regress_steps: 10000
  regress_lr: 0.005
  regress_batch_size: 20
  hidden: 128
  boot_steps: 10000
  boot_batch_size: 24
  boot_goal_batch: 64
  boot_lr: 0.001
  boot_rank: 7
  dqn_lr: 0.001
  dqn_buffer_size: 100000
  dqn_learning_starts: 1000
  dqn_batch_size: 64
  dqn_train_freq: 4
  dqn_target_update_interval: 1000
  dqn_exploration_fraction: 0.2
  dqn_exploration_final_eps: 0.05
  dqn_hidden: 256
  dqn_n_sampled_goal: 4
