# Params of the paper-figure experiments (experiments/dvc.yaml). Lists are sweeps: one DVC
# stage (cell) per value, cached on its own, so widening a list runs only the new cells.
fig5_rank:
  ranks: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
  sparsity: 0.5          # fraction of (s, a, g) entries hidden
  seeds: 10              # seeds 0..9 in every cell
  method: optspace       # optspace | masked_sgd | svd_zero_fill
  iterations: 50         # iteration budget of the method (50: the reference OptSpace code's default)
  tau: 0.05              # policy-quality temperature
fig6_sparsity:
  sparsities: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]
  rank: 7
  seeds: 10
  method: optspace
  iterations: 50
  tau: 0.05
fig4_factors:
  rank: 3
  goals: 5
fig7_interpolation:
  samples: [100, 300, 1000, 3000, 10000, 30000, 100000]  # regression samples (steps x batch_size)
  train_goal_fraction: 0.5
  rank: 7
  seeds: 10
  state_features: onehot   # phi input: onehot | coords
  goal_features: coords    # psi input: coords | onehot
  lr: 0.005
  batch_size: 20
  hidden: 128
  tau: 0.05
fig8_extrapolation:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  test_room: 3             # 0 top-left, 1 top-right, 2 bottom-left, 3 bottom-right
  arch: partially_symmetric  # partially_symmetric | two_stream
  features: coords         # shared input of states and goals: coords | onehot
  rank: 7
  steps: 10000             # two-stage regression updates
  fine_tune_steps: 0       # optional third stage: e2e fine-tuning updates
  lr: 0.005
  batch_size: 20
  hidden: 128
  tau: 0.05
  figure_goals: 3
fig3_learning_curves:
  methods: [e2e_concat, e2e_dot, two_stage_dot]
  train_goal_fraction: 0.5
  rank: 7
  seeds: 10
  steps: 4000
  eval_every: 200
  state_features: onehot
  goal_features: coords
  lr: 0.005
  batch_size: 20
  hidden: 128
  tau: 0.05
