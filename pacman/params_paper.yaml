# Every key, its meaning and default: docs/params.md (generated from the config dataclasses).
# Ms Pacman, the paper preset (section 5.2, supplement C): a Horde of 150 demons (29 seed the UVFA,
# the other 121 are the held-out pellets' own demons, the "larger Horde" of Fig. 10), one DQN per
# demon (mode: separate), on a GPU. Not run here; expected cost in pacman/README.md ("Presets").
# Use:  cp pacman/params_paper.yaml pacman/params.yaml && dvc repro pacman/dvc.yaml
generate:
  steps: 500000               # 2,000,000 emulator frames; the uint8 frame store is 3.5 GB
  episode_length: 100
  seed: 0
  persistence: 0.0
pellets:
  train: 29
  test: 121                   # all the other pellets: 29 + 121 = the paper's 150 demons
  seed: 3
compute:
  device: cuda
  threads: 8
horde:
  demons: neural
  tabular_updates: 3000000
  tabular_lr: 0.1
  workers: 1                  # the Horde split by pellet over Ray tasks (1: one process, no Ray)
  mode: separate              # one DQN per demon, as the paper
  updates: 200000
  batch_size: 32
  lr: 0.00025
  optimiser: adam
  loss: huber
  target_update_every: 2000
  grad_clip: 10.0
  gamma: 0.95
  seed: 1
  log_every: 1000
factorise:
  rank: 10
regress:
  phi: tabular
  hidden: 100
  layers: 4
  steps: 10000
  batch_size: 20
  lr: 0.001
  phi_steps: 50000
  phi_batch_size: 32
  phi_lr: 0.00025
  seed: 2
  log_every: 100
evaluate:
  starts: 20
  max_steps: 200
  tau: 0.01
  seed: 4
  workers: 2
