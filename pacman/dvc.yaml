# Ms Pacman (section 5.2, supplement C, Fig. 10): Horde of pellet demons -> matrix -> SVD -> UVFA -> value maps, reach rates.
# Run with:  dvc repro pacman/dvc.yaml      (paper preset: see pacman/README.md, "Presets")
# Every stage runs from the repository root (wdir: ..); params come from pacman/params.yaml, listed key by key
# so a change reruns only the stages that read it. Artefacts live under data/pacman, models/pacman, reports/pacman.
stages:
  generate:
    wdir: ..
    cmd: >-
      python stages/pacman_generate.py --params pacman/params.yaml
      --out data/pacman/experience.mcap
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/architectures.py
      - src/uvfa/bootstrap.py
      - src/uvfa/config.py
      - src/uvfa/envs.py
      - src/uvfa/errors.py
      - src/uvfa/experience.py
      - src/uvfa/factorise.py
      - src/uvfa/goals.py
      - src/uvfa/gridworld.py
      - src/uvfa/io.py
      - src/uvfa/lava_layouts
      - src/uvfa/lavaworld.py
      - src/uvfa/ms_pacman.py
      - src/uvfa/networks.py
      - src/uvfa/neural_horde.py
      - src/uvfa/pacman_log.py
      - src/uvfa/pacman_uvfa.py
      - src/uvfa/training.py
      - stages/_common.py
      - stages/pacman_generate.py
    params:
      - pacman/params.yaml:
          - generate.steps
          - generate.episode_length
          - generate.seed
    outs:
      - data/pacman/experience.mcap

  horde:
    wdir: ..
    cmd: >-
      python stages/pacman_horde.py --params pacman/params.yaml
      --split train
      --model models/pacman/horde.pt
      --log data/pacman/experience.mcap
      --goals data/pacman/horde/goals.parquet
      --model-config models/pacman/horde.json
      --loss reports/pacman/horde/loss.csv
      --loss-figure reports/pacman/figures/horde_loss.png
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/architectures.py
      - src/uvfa/bootstrap.py
      - src/uvfa/config.py
      - src/uvfa/envs.py
      - src/uvfa/errors.py
      - src/uvfa/experience.py
      - src/uvfa/factorise.py
      - src/uvfa/goals.py
      - src/uvfa/gridworld.py
      - src/uvfa/io.py
      - src/uvfa/lava_layouts
      - src/uvfa/lavaworld.py
      - src/uvfa/ms_pacman.py
      - src/uvfa/networks.py
      - src/uvfa/neural_horde.py
      - src/uvfa/pacman_log.py
      - src/uvfa/pacman_uvfa.py
      - src/uvfa/plots.py
      - src/uvfa/training.py
      - stages/_common.py
      - stages/_pacman.py
      - stages/pacman_horde.py
      - data/pacman/experience.mcap
    params:
      - pacman/params.yaml:
          - pellets.train
          - pellets.test
          - pellets.seed
          - compute.device
          - compute.threads
          - horde.mode
          - horde.updates
          - horde.batch_size
          - horde.lr
          - horde.optimiser
          - horde.loss
          - horde.target_update_every
          - horde.grad_clip
          - horde.gamma
          - horde.seed
          - horde.log_every
    outs:
      - data/pacman/horde/goals.parquet
      - models/pacman/horde.pt
      - models/pacman/horde.json
      - reports/pacman/horde/loss.csv:
          cache: false
      - reports/pacman/figures/horde_loss.png:
          cache: false

  reference:
    wdir: ..
    cmd: >-
      python stages/pacman_horde.py --params pacman/params.yaml
      --split test
      --model models/pacman/reference.pt
      --log data/pacman/experience.mcap
      --goals data/pacman/horde/goals.parquet
      --model-config models/pacman/reference.json
      --loss reports/pacman/reference/loss.csv
      --loss-figure reports/pacman/figures/reference_loss.png
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/architectures.py
      - src/uvfa/bootstrap.py
      - src/uvfa/config.py
      - src/uvfa/envs.py
      - src/uvfa/errors.py
      - src/uvfa/experience.py
      - src/uvfa/factorise.py
      - src/uvfa/goals.py
      - src/uvfa/gridworld.py
      - src/uvfa/io.py
      - src/uvfa/lava_layouts
      - src/uvfa/lavaworld.py
      - src/uvfa/ms_pacman.py
      - src/uvfa/networks.py
      - src/uvfa/neural_horde.py
      - src/uvfa/pacman_log.py
      - src/uvfa/pacman_uvfa.py
      - src/uvfa/plots.py
      - src/uvfa/training.py
      - stages/_common.py
      - stages/_pacman.py
      - stages/pacman_horde.py
      - data/pacman/experience.mcap
      - data/pacman/horde/goals.parquet
    params:
      - pacman/params.yaml:
          - compute.device
          - compute.threads
          - horde.mode
          - horde.updates
          - horde.batch_size
          - horde.lr
          - horde.optimiser
          - horde.loss
          - horde.target_update_every
          - horde.grad_clip
          - horde.gamma
          - horde.seed
          - horde.log_every
    outs:
      - models/pacman/reference.pt
      - models/pacman/reference.json
      - reports/pacman/reference/loss.csv:
          cache: false
      - reports/pacman/figures/reference_loss.png:
          cache: false

  matrix:
    wdir: ..
    cmd: >-
      python stages/pacman_matrix.py --params pacman/params.yaml
      --log data/pacman/experience.mcap
      --model models/pacman/horde.pt
      --model-config models/pacman/horde.json
      --out data/pacman/matrix/values.parquet
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/architectures.py
      - src/uvfa/bootstrap.py
      - src/uvfa/config.py
      - src/uvfa/envs.py
      - src/uvfa/errors.py
      - src/uvfa/experience.py
      - src/uvfa/factorise.py
      - src/uvfa/goals.py
      - src/uvfa/gridworld.py
      - src/uvfa/io.py
      - src/uvfa/lava_layouts
      - src/uvfa/lavaworld.py
      - src/uvfa/ms_pacman.py
      - src/uvfa/networks.py
      - src/uvfa/neural_horde.py
      - src/uvfa/pacman_log.py
      - src/uvfa/pacman_uvfa.py
      - src/uvfa/training.py
      - stages/_common.py
      - stages/pacman_matrix.py
      - data/pacman/experience.mcap
      - models/pacman/horde.pt
      - models/pacman/horde.json
    params:
      - pacman/params.yaml:
          - compute.device
          - compute.threads
    outs:
      - data/pacman/matrix/values.parquet

  factorise:
    wdir: ..
    cmd: >-
      python stages/pacman_factorise.py --params pacman/params.yaml
      --matrix data/pacman/matrix/values.parquet
      --state-embeddings data/pacman/factors/state_embeddings.parquet
      --goal-embeddings data/pacman/factors/goal_embeddings.parquet
      --metrics reports/pacman/factorise.json
      --singular-values reports/pacman/factorise/singular_values.csv
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/architectures.py
      - src/uvfa/bootstrap.py
      - src/uvfa/config.py
      - src/uvfa/envs.py
      - src/uvfa/errors.py
      - src/uvfa/experience.py
      - src/uvfa/factorise.py
      - src/uvfa/goals.py
      - src/uvfa/gridworld.py
      - src/uvfa/io.py
      - src/uvfa/lava_layouts
      - src/uvfa/lavaworld.py
      - src/uvfa/matrix.py
      - src/uvfa/ms_pacman.py
      - src/uvfa/networks.py
      - src/uvfa/neural_horde.py
      - src/uvfa/pacman_log.py
      - src/uvfa/pacman_uvfa.py
      - src/uvfa/training.py
      - stages/_common.py
      - stages/pacman_factorise.py
      - data/pacman/matrix/values.parquet
    params:
      - pacman/params.yaml:
          - factorise.rank
    outs:
      - data/pacman/factors/state_embeddings.parquet
      - data/pacman/factors/goal_embeddings.parquet
      - reports/pacman/factorise/singular_values.csv:
          cache: false
    metrics:
      - reports/pacman/factorise.json:
          cache: false

  regress:
    wdir: ..
    cmd: >-
      python stages/pacman_regress.py --params pacman/params.yaml
      --state-embeddings data/pacman/factors/state_embeddings.parquet
      --goal-embeddings data/pacman/factors/goal_embeddings.parquet
      --log data/pacman/experience.mcap
      --model models/pacman/uvfa.pt
      --model-config models/pacman/uvfa.json
      --metrics reports/pacman/regress.json
      --psi-loss reports/pacman/regress/psi_loss.csv
      --phi-loss reports/pacman/regress/phi_loss.csv
      --loss-figure reports/pacman/figures/regress_loss.png
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/architectures.py
      - src/uvfa/bootstrap.py
      - src/uvfa/config.py
      - src/uvfa/envs.py
      - src/uvfa/errors.py
      - src/uvfa/experience.py
      - src/uvfa/factorise.py
      - src/uvfa/goals.py
      - src/uvfa/gridworld.py
      - src/uvfa/io.py
      - src/uvfa/lava_layouts
      - src/uvfa/lavaworld.py
      - src/uvfa/ms_pacman.py
      - src/uvfa/networks.py
      - src/uvfa/neural_horde.py
      - src/uvfa/pacman_log.py
      - src/uvfa/pacman_uvfa.py
      - src/uvfa/plots.py
      - src/uvfa/training.py
      - stages/_common.py
      - stages/pacman_regress.py
      - data/pacman/experience.mcap
      - data/pacman/factors/state_embeddings.parquet
      - data/pacman/factors/goal_embeddings.parquet
    params:
      - pacman/params.yaml:
          - compute.device
          - compute.threads
          - regress.phi
          - regress.hidden
          - regress.layers
          - regress.steps
          - regress.batch_size
          - regress.lr
          - regress.phi_steps
          - regress.phi_batch_size
          - regress.phi_lr
          - regress.seed
          - regress.log_every
    outs:
      - models/pacman/uvfa.pt
      - models/pacman/uvfa.json
      - reports/pacman/regress/psi_loss.csv:
          cache: false
      - reports/pacman/regress/phi_loss.csv:
          cache: false
      - reports/pacman/figures/regress_loss.png:
          cache: false
    metrics:
      - reports/pacman/regress.json:
          cache: false

  evaluate:
    wdir: ..
    cmd: >-
      python stages/pacman_evaluate.py --params pacman/params.yaml
      --goals data/pacman/horde/goals.parquet
      --uvfa models/pacman/uvfa.pt
      --horde models/pacman/horde.pt
      --reference models/pacman/reference.pt
      --maps data/pacman/eval/value_maps.parquet
      --per-pellet reports/pacman/per_pellet.csv
      --reach reports/pacman/reach.csv
      --metrics reports/pacman/metrics.json
      --figure reports/pacman/figures/value_maps.png
      --factors-figure reports/pacman/figures/state_factors.png
      --uvfa-config models/pacman/uvfa.json
      --horde-config models/pacman/horde.json
      --reference-config models/pacman/reference.json
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/architectures.py
      - src/uvfa/bootstrap.py
      - src/uvfa/config.py
      - src/uvfa/envs.py
      - src/uvfa/errors.py
      - src/uvfa/experience.py
      - src/uvfa/factorise.py
      - src/uvfa/goals.py
      - src/uvfa/gridworld.py
      - src/uvfa/io.py
      - src/uvfa/lava_layouts
      - src/uvfa/lavaworld.py
      - src/uvfa/ms_pacman.py
      - src/uvfa/networks.py
      - src/uvfa/neural_horde.py
      - src/uvfa/pacman_log.py
      - src/uvfa/pacman_plots.py
      - src/uvfa/pacman_uvfa.py
      - src/uvfa/plots.py
      - src/uvfa/training.py
      - stages/_common.py
      - stages/_pacman.py
      - stages/pacman_evaluate.py
      - data/pacman/horde/goals.parquet
      - models/pacman/horde.pt
      - models/pacman/horde.json
      - models/pacman/reference.pt
      - models/pacman/reference.json
      - models/pacman/uvfa.pt
      - models/pacman/uvfa.json
    params:
      - pacman/params.yaml:
          - compute.device
          - compute.threads
          - evaluate.starts
          - evaluate.max_steps
          - evaluate.tau
          - evaluate.seed
    outs:
      - data/pacman/eval/value_maps.parquet
      - reports/pacman/per_pellet.csv:
          cache: false
      - reports/pacman/reach.csv:
          cache: false
      - reports/pacman/figures/value_maps.png:
          cache: false
      - reports/pacman/figures/state_factors.png:
          cache: false
    metrics:
      - reports/pacman/metrics.json:
          cache: false

plots:
  - horde_loss:
      x: step
      y:
        ../reports/pacman/horde/loss.csv: loss
        ../reports/pacman/reference/loss.csv: loss
      title: TD loss of the training Horde and of the reference Horde
  - psi_loss:
      x: step
      y:
        ../reports/pacman/regress/psi_loss.csv: loss
      title: psi regression loss (MSE to psi_hat)
  - singular_values:
      x: index
      y:
        ../reports/pacman/factorise/singular_values.csv: singular_value
      title: Singular values of the Ms Pacman matrix M
  - per_pellet_map_mse:
      template: scatter
      x: pellet
      y:
        ../reports/pacman/per_pellet.csv: map_mse
      title: Value-map MSE per pellet (UVFA vs demon; split column tells train from test)
  - ../reports/pacman/figures/value_maps.png
  - ../reports/pacman/figures/state_factors.png
