# Ms Pacman (section 5.2, supplement C): the CPU default preset. Every key is described in pacman/README.md.
# The paper preset is pacman/params_paper.yaml (see pacman/README.md, "Presets").
generate:
  steps: 40000                # b1: agent steps of the uniform random policy (4 emulator frames each)
  episode_length: 100         # restart at a random legal cell after this many steps (or a lost life)
  seed: 0
pellets:
  train: 29                   # pellets with a demon in the training Horde (section 5.2: 29)
  test: 5                     # held-out pellets, drawn from the rest (section 5.2: 5)
  seed: 3
compute:
  device: cpu                 # cpu | cuda
  threads: 1                  # torch CPU threads for the conv work (1: see README, "Threads")
horde:
  mode: shared                # shared: one conv torso + a 4-action head per demon (CPU); separate: one DQN per demon
  updates: 10000              # b2: minibatch updates, every demon on each
  batch_size: 32
  lr: 0.0005                  # Adam
  optimiser: adam             # adam | rmsprop | sgd
  loss: huber                 # huber | mse
  target_update_every: 250    # 0 = no target network
  grad_clip: 10.0             # max global gradient L2 norm, 0 = none
  gamma: 0.95                 # gamma_ext of the pseudo-discount (supplement C)
  seed: 1                     # the reference Horde (test pellets) uses seed + 1
  log_every: 250
factorise:
  rank: 10                    # n (supplement C)
regress:
  phi: tabular                # tabular over (cell, action) | conv over the frames
  hidden: 100                 # psi: 4 hidden layers of 100 ReLU (supplement C)
  layers: 4
  steps: 10000                # psi: 10,000 minibatches of 20, Adam lr 0.001 (supplement C)
  batch_size: 20
  lr: 0.001
  phi_steps: 5000             # conv phi only
  phi_batch_size: 32
  phi_lr: 0.0005
  seed: 2
  log_every: 100
evaluate:
  starts: 20                  # random legal starts per test pellet, ghosts active
  max_steps: 200              # steps a run has to eat the pellet
  tau: 0.01                   # soft-max temperature of the UVFA's and the demons' policies
  seed: 4
