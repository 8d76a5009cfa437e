# Every key, its meaning and default: docs/params.md (generated from the config dataclasses).
# Ms Pacman, the CPU default preset; the paper preset is pacman/params_paper.yaml (pacman/README.md, "Presets").
generate:
  steps: 120000
  episode_length: 10          # short episodes: restarts land on fresh pellets (pacman/README.md, "Presets")
  seed: 0
  persistence: 0.75
pellets:
  train: 29
  test: 5
  seed: 3
compute:
  device: cpu
  threads: 1                  # 1: see pacman/README.md, "Threads"
horde:
  demons: tabular             # Q tables over Pacman's cell (RAM); neural: DQN demons on frames (the paper's)
  tabular_updates: 3000000
  tabular_lr: 0.1
  workers: 1                  # the Horde split by pellet over Ray tasks (1: one process, no Ray)
  mode: shared
  updates: 10000
  batch_size: 32
  lr: 0.0005
  optimiser: adam
  loss: huber
  target_update_every: 250
  grad_clip: 10.0
  gamma: 0.95
  seed: 1
  log_every: 250
factorise:
  rank: 10
regress:
  phi: tabular
  hidden: 100
  layers: 4
  steps: 10000
  batch_size: 20
  lr: 0.001
  phi_steps: 5000
  phi_batch_size: 32
  phi_lr: 0.0005
  seed: 2
  log_every: 100
evaluate:
  starts: 100
  max_steps: 200
  tau: 0.01
  seed: 4
  workers: 2
