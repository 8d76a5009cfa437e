# Every param, its meaning and default, is described in README.md (section "Params").
env:
  name: four_rooms              # built-in layout, or "file" to read env.layout_file
  layout_file: layouts/example.txt  # ASCII layout under layouts/, used when name is "file"
  gamma: 0.9                    # external discount gamma_ext (not stated in the paper)
generate:
  steps: 20000                  # b1: transitions in the history
  episode_length: 100           # steps per episode of the random behaviour policy
  seed: 0
horde:
  train_goal_fraction: 0.5      # fraction of states that get a demon (training goals G_T)
  demons: tabular               # tabular | neural (Q-networks over the logged pixel observations)
  updates: 1000000              # b2: demon updates (tabular)
  lr: 0.5                       # Q-learning step size (tabular)
  seed: 1
  neural_updates: 5000          # neural demons: minibatch updates, each updates every demon
  neural_batch_size: 32
  neural_lr: 0.001              # Adam
  neural_hidden: 128            # width of the shared torso's two hidden layers
  neural_loss: huber            # huber | mse
  neural_target_update_every: 500  # 0 = no target network
  device: cpu                   # cpu | cuda (neural demons)
factorise:
  rank: 7                       # n
regress:
  steps: 10000                  # b3: regression updates
  lr: 0.005                     # Adam (supplement B)
  batch_size: 20                # (supplement B)
  hidden: 128                   # two hidden ReLU layers of this width (supplement B)
  state_features: onehot        # phi input: onehot | coords (joined with a one-hot action)
  goal_features: coords         # psi input: coords | onehot
  seed: 2
  device: cpu                   # cpu | cuda
  log_every: 100                # steps per point of the loss curve
evaluate:
  tau: 0.05                     # soft-max temperature of policy quality (supplement A)
  figure_goals: 3               # test goals drawn in reports/figures/value_maps.png
  device: cpu                   # cpu | cuda
bootstrap:                      # direct bootstrapping (section 5.3, Equation 1): no Horde
  steps: 10000                  # updates (the paper: 10^4)
  batch_size: 16                # transitions per update
  goal_batch: 1000              # 0 = one random goal per transition; k = k random goals shared by the batch (>= S: all)
  lr: 0.001                     # Adam
  target_update_every: 0        # 0 = targets from the model itself; k = from a copy refreshed every k updates
  held_out_fraction: 0.25       # (s, g) pairs never updated
  h: distance                   # distance: h = gamma_h ** ||phi(s, a) - psi(g)||; dot
  gamma_h: 0.9
  rank: 15
  hidden: 128
  state_features: onehot        # onehot | coords | observation
  goal_features: onehot
  tau: 0.05
  seed: 3
  device: cpu
  log_every: 100
