# Ms Pacman (section 5.2, supplement C, Fig. 10): Horde of pellet demons -> matrix -> SVD -> UVFA -> value maps, reach rates.
# A DVC project of its own (dvc init --subdir), so that the root pipeline's `dvc repro` and `dvc status` neither
# parse nor list it. Run with:  make pacman   or   cd pacman && dvc repro   (paper preset: see README.md, "Presets")
# Paths are relative to this folder; params come from params.yaml beside this file, listed key by key so a change
# reruns only the stages that read it. Cached artefacts live under pacman/data and pacman/models (DVC caches only
# outputs inside its project), figures and metrics under reports/pacman.
stages:
  generate:
    cmd: >-
      python ../stages/pacman_generate.py
      --params params.yaml
      --out data/experience.mcap
    deps:
      - ../src/uvfa/__init__.py
      - ../src/uvfa/core/__init__.py
      - ../src/uvfa/core/completion.py
      - ../src/uvfa/core/config.py
      - ../src/uvfa/core/errors.py
      - ../src/uvfa/core/factorise.py
      - ../src/uvfa/core/goals.py
      - ../src/uvfa/core/matrix.py
      - ../src/uvfa/core/mdp.py
      - ../src/uvfa/core/metrics.py
      - ../src/uvfa/core/policy.py
      - ../src/uvfa/core/truth.py
      - ../src/uvfa/core/validate.py
      - ../src/uvfa/data/__init__.py
      - ../src/uvfa/data/experience.py
      - ../src/uvfa/data/io.py
      - ../src/uvfa/data/pacman_log.py
      - ../src/uvfa/envs/__init__.py
      - ../src/uvfa/envs/gridworld.py
      - ../src/uvfa/envs/lava_layouts
      - ../src/uvfa/envs/lavaworld.py
      - ../src/uvfa/envs/ms_pacman.py
      - ../src/uvfa/envs/tabular.py
      - ../src/uvfa/envs/world.py
      - ../src/uvfa/experiments/__init__.py
      - ../src/uvfa/experiments/pacman.py
      - ../src/uvfa/learn/__init__.py
      - ../src/uvfa/learn/bootstrap.py
      - ../src/uvfa/learn/horde.py
      - ../src/uvfa/learn/neural_horde.py
      - ../src/uvfa/learn/supervised.py
      - ../src/uvfa/learn/td.py
      - ../src/uvfa/learn/training.py
      - ../src/uvfa/models/__init__.py
      - ../src/uvfa/models/architectures.py
      - ../src/uvfa/models/networks.py
      - ../src/uvfa/models/reachability.py
      - ../src/uvfa/models/state.py
      - ../stages/_common.py
      - ../stages/pacman_generate.py
    params:
      - generate.steps
      - generate.episode_length
      - generate.seed
      - generate.persistence
    outs:
      - data/experience.mcap
  horde:
    cmd: >-
      python ../stages/pacman_horde.py
      --params params.yaml
      --split train
      --model models/horde.pt
      --log data/experience.mcap
      --goals data/horde/goals.parquet
      --model-config models/horde.json
      --loss ../reports/pacman/horde/loss.csv
      --loss-figure ../reports/pacman/figures/horde_loss.png
    deps:
      - ../src/uvfa/__init__.py
      - ../src/uvfa/core/__init__.py
      - ../src/uvfa/core/completion.py
      - ../src/uvfa/core/config.py
      - ../src/uvfa/core/errors.py
      - ../src/uvfa/core/factorise.py
      - ../src/uvfa/core/goals.py
      - ../src/uvfa/core/matrix.py
      - ../src/uvfa/core/mdp.py
      - ../src/uvfa/core/metrics.py
      - ../src/uvfa/core/policy.py
      - ../src/uvfa/core/truth.py
      - ../src/uvfa/core/validate.py
      - ../src/uvfa/data/__init__.py
      - ../src/uvfa/data/experience.py
      - ../src/uvfa/data/io.py
      - ../src/uvfa/data/pacman_log.py
      - ../src/uvfa/envs/__init__.py
      - ../src/uvfa/envs/gridworld.py
      - ../src/uvfa/envs/lava_layouts
      - ../src/uvfa/envs/lavaworld.py
      - ../src/uvfa/envs/ms_pacman.py
      - ../src/uvfa/envs/tabular.py
      - ../src/uvfa/envs/world.py
      - ../src/uvfa/experiments/__init__.py
      - ../src/uvfa/experiments/pacman.py
      - ../src/uvfa/learn/__init__.py
      - ../src/uvfa/learn/bootstrap.py
      - ../src/uvfa/learn/horde.py
      - ../src/uvfa/learn/neural_horde.py
      - ../src/uvfa/learn/supervised.py
      - ../src/uvfa/learn/td.py
      - ../src/uvfa/learn/training.py
      - ../src/uvfa/models/__init__.py
      - ../src/uvfa/models/architectures.py
      - ../src/uvfa/models/networks.py
      - ../src/uvfa/models/reachability.py
      - ../src/uvfa/models/state.py
      - ../src/uvfa/plots/__init__.py
      - ../src/uvfa/plots/pipeline.py
      - ../stages/_common.py
      - ../stages/_pacman.py
      - ../stages/pacman_horde.py
      - data/experience.mcap
    params:
      - pellets.train
      - pellets.test
      - pellets.seed
      - compute.device
      - compute.threads
      - horde.demons
      - horde.tabular_updates
      - horde.tabular_lr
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
      - data/horde/goals.parquet
      - models/horde.pt
      - models/horde.json
      - ../reports/pacman/horde/loss.csv:
          cache: false
      - ../reports/pacman/figures/horde_loss.png:
          cache: false

  reference:
    cmd: >-
      python ../stages/pacman_horde.py
      --params params.yaml
      --split test
      --model models/reference.pt
      --log data/experience.mcap
      --goals data/horde/goals.parquet
      --model-config models/reference.json
      --loss ../reports/pacman/reference/loss.csv
      --loss-figure ../reports/pacman/figures/reference_loss.png
    deps:
      - ../src/uvfa/__init__.py
      - ../src/uvfa/core/__init__.py
      - ../src/uvfa/core/completion.py
      - ../src/uvfa/core/config.py
      - ../src/uvfa/core/errors.py
      - ../src/uvfa/core/factorise.py
      - ../src/uvfa/core/goals.py
      - ../src/uvfa/core/matrix.py
      - ../src/uvfa/core/mdp.py
      - ../src/uvfa/core/metrics.py
      - ../src/uvfa/core/policy.py
      - ../src/uvfa/core/truth.py
      - ../src/uvfa/core/validate.py
      - ../src/uvfa/data/__init__.py
      - ../src/uvfa/data/experience.py
      - ../src/uvfa/data/io.py
      - ../src/uvfa/data/pacman_log.py
      - ../src/uvfa/envs/__init__.py
      - ../src/uvfa/envs/gridworld.py
      - ../src/uvfa/envs/lava_layouts
      - ../src/uvfa/envs/lavaworld.py
      - ../src/uvfa/envs/ms_pacman.py
      - ../src/uvfa/envs/tabular.py
      - ../src/uvfa/envs/world.py
      - ../src/uvfa/experiments/__init__.py
      - ../src/uvfa/experiments/pacman.py
      - ../src/uvfa/learn/__init__.py
      - ../src/uvfa/learn/bootstrap.py
      - ../src/uvfa/learn/horde.py
      - ../src/uvfa/learn/neural_horde.py
      - ../src/uvfa/learn/supervised.py
      - ../src/uvfa/learn/td.py
      - ../src/uvfa/learn/training.py
      - ../src/uvfa/models/__init__.py
      - ../src/uvfa/models/architectures.py
      - ../src/uvfa/models/networks.py
      - ../src/uvfa/models/reachability.py
      - ../src/uvfa/models/state.py
      - ../src/uvfa/plots/__init__.py
      - ../src/uvfa/plots/pipeline.py
      - ../stages/_common.py
      - ../stages/_pacman.py
      - ../stages/pacman_horde.py
      - data/experience.mcap
      - data/horde/goals.parquet
    params:
      - compute.device
      - compute.threads
      - horde.demons
      - horde.tabular_updates
      - horde.tabular_lr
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
      - models/reference.pt
      - models/reference.json
      - ../reports/pacman/reference/loss.csv:
          cache: false
      - ../reports/pacman/figures/reference_loss.png:
          cache: false

  matrix:
    cmd: >-
      python ../stages/pacman_matrix.py
      --params params.yaml
      --log data/experience.mcap
      --model models/horde.pt
      --model-config models/horde.json
      --out data/matrix/values.parquet
    deps:
      - ../src/uvfa/__init__.py
      - ../src/uvfa/core/__init__.py
      - ../src/uvfa/core/completion.py
      - ../src/uvfa/core/config.py
      - ../src/uvfa/core/errors.py
      - ../src/uvfa/core/factorise.py
      - ../src/uvfa/core/goals.py
      - ../src/uvfa/core/matrix.py
      - ../src/uvfa/core/mdp.py
      - ../src/uvfa/core/metrics.py
      - ../src/uvfa/core/policy.py
      - ../src/uvfa/core/truth.py
      - ../src/uvfa/core/validate.py
      - ../src/uvfa/data/__init__.py
      - ../src/uvfa/data/experience.py
      - ../src/uvfa/data/io.py
      - ../src/uvfa/data/pacman_log.py
      - ../src/uvfa/envs/__init__.py
      - ../src/uvfa/envs/gridworld.py
      - ../src/uvfa/envs/lava_layouts
      - ../src/uvfa/envs/lavaworld.py
      - ../src/uvfa/envs/ms_pacman.py
      - ../src/uvfa/envs/tabular.py
      - ../src/uvfa/envs/world.py
      - ../src/uvfa/experiments/__init__.py
      - ../src/uvfa/experiments/pacman.py
      - ../src/uvfa/learn/__init__.py
      - ../src/uvfa/learn/bootstrap.py
      - ../src/uvfa/learn/horde.py
      - ../src/uvfa/learn/neural_horde.py
      - ../src/uvfa/learn/supervised.py
      - ../src/uvfa/learn/td.py
      - ../src/uvfa/learn/training.py
      - ../src/uvfa/models/__init__.py
      - ../src/uvfa/models/architectures.py
      - ../src/uvfa/models/networks.py
      - ../src/uvfa/models/reachability.py
      - ../src/uvfa/models/state.py
      - ../stages/_common.py
      - ../stages/pacman_matrix.py
      - data/experience.mcap
      - models/horde.pt
      - models/horde.json
    params:
      - compute.device
      - compute.threads
    outs:
      - data/matrix/values.parquet
  factorise:
    cmd: >-
      python ../stages/factorise.py
      --params params.yaml
      --sections pacman
      --stage-name pacman_factorise
      --state-column cell
      --goal-column pellet
      --t-description "step index"
      --state-description "Pacman's legal cell in s_t"
      --goal-description "training pellet g"
      --goals-key pellets
      --energy-key energy_kept
      --matrix data/matrix/values.parquet
      --state-embeddings data/factors/state_embeddings.parquet
      --goal-embeddings data/factors/goal_embeddings.parquet
      --metrics ../reports/pacman/factorise.json
      --singular-values ../reports/pacman/factorise/singular_values.csv
    deps:
      - ../src/uvfa/__init__.py
      - ../src/uvfa/core/__init__.py
      - ../src/uvfa/core/completion.py
      - ../src/uvfa/core/config.py
      - ../src/uvfa/core/errors.py
      - ../src/uvfa/core/factorise.py
      - ../src/uvfa/core/goals.py
      - ../src/uvfa/core/matrix.py
      - ../src/uvfa/core/mdp.py
      - ../src/uvfa/core/metrics.py
      - ../src/uvfa/core/policy.py
      - ../src/uvfa/core/truth.py
      - ../src/uvfa/core/validate.py
      - ../src/uvfa/data/__init__.py
      - ../src/uvfa/data/experience.py
      - ../src/uvfa/data/io.py
      - ../src/uvfa/data/pacman_log.py
      - ../src/uvfa/envs/__init__.py
      - ../src/uvfa/envs/gridworld.py
      - ../src/uvfa/envs/lava_layouts
      - ../src/uvfa/envs/lavaworld.py
      - ../src/uvfa/envs/ms_pacman.py
      - ../src/uvfa/envs/tabular.py
      - ../src/uvfa/envs/world.py
      - ../src/uvfa/experiments/__init__.py
      - ../src/uvfa/experiments/pacman.py
      - ../src/uvfa/learn/__init__.py
      - ../src/uvfa/learn/bootstrap.py
      - ../src/uvfa/learn/horde.py
      - ../src/uvfa/learn/neural_horde.py
      - ../src/uvfa/learn/supervised.py
      - ../src/uvfa/learn/td.py
      - ../src/uvfa/learn/training.py
      - ../src/uvfa/models/__init__.py
      - ../src/uvfa/models/architectures.py
      - ../src/uvfa/models/networks.py
      - ../src/uvfa/models/reachability.py
      - ../src/uvfa/models/state.py
      - ../stages/_common.py
      - ../stages/factorise.py
      - data/matrix/values.parquet
    params:
      - factorise.rank
    outs:
      - data/factors/state_embeddings.parquet
      - data/factors/goal_embeddings.parquet
      - ../reports/pacman/factorise/singular_values.csv:
          cache: false
    metrics:
      - ../reports/pacman/factorise.json:
          cache: false

  regress:
    cmd: >-
      python ../stages/pacman_regress.py
      --params params.yaml
      --state-embeddings data/factors/state_embeddings.parquet
      --goal-embeddings data/factors/goal_embeddings.parquet
      --log data/experience.mcap
      --model models/uvfa.pt
      --model-config models/uvfa.json
      --metrics ../reports/pacman/regress.json
      --psi-loss ../reports/pacman/regress/psi_loss.csv
      --phi-loss ../reports/pacman/regress/phi_loss.csv
      --loss-figure ../reports/pacman/figures/regress_loss.png
    deps:
      - ../src/uvfa/__init__.py
      - ../src/uvfa/core/__init__.py
      - ../src/uvfa/core/completion.py
      - ../src/uvfa/core/config.py
      - ../src/uvfa/core/errors.py
      - ../src/uvfa/core/factorise.py
      - ../src/uvfa/core/goals.py
      - ../src/uvfa/core/matrix.py
      - ../src/uvfa/core/mdp.py
      - ../src/uvfa/core/metrics.py
      - ../src/uvfa/core/policy.py
      - ../src/uvfa/core/truth.py
      - ../src/uvfa/core/validate.py
      - ../src/uvfa/data/__init__.py
      - ../src/uvfa/data/experience.py
      - ../src/uvfa/data/io.py
      - ../src/uvfa/data/pacman_log.py
      - ../src/uvfa/envs/__init__.py
      - ../src/uvfa/envs/gridworld.py
      - ../src/uvfa/envs/lava_layouts
      - ../src/uvfa/envs/lavaworld.py
      - ../src/uvfa/envs/ms_pacman.py
      - ../src/uvfa/envs/tabular.py
      - ../src/uvfa/envs/world.py
      - ../src/uvfa/experiments/__init__.py
      - ../src/uvfa/experiments/pacman.py
      - ../src/uvfa/learn/__init__.py
      - ../src/uvfa/learn/bootstrap.py
      - ../src/uvfa/learn/horde.py
      - ../src/uvfa/learn/neural_horde.py
      - ../src/uvfa/learn/supervised.py
      - ../src/uvfa/learn/td.py
      - ../src/uvfa/learn/training.py
      - ../src/uvfa/models/__init__.py
      - ../src/uvfa/models/architectures.py
      - ../src/uvfa/models/networks.py
      - ../src/uvfa/models/reachability.py
      - ../src/uvfa/models/state.py
      - ../src/uvfa/plots/__init__.py
      - ../src/uvfa/plots/pipeline.py
      - ../stages/_common.py
      - ../stages/pacman_regress.py
      - data/experience.mcap
      - data/factors/state_embeddings.parquet
      - data/factors/goal_embeddings.parquet
    params:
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
      - models/uvfa.pt
      - models/uvfa.json
      - ../reports/pacman/regress/psi_loss.csv:
          cache: false
      - ../reports/pacman/regress/phi_loss.csv:
          cache: false
      - ../reports/pacman/figures/regress_loss.png:
          cache: false
    metrics:
      - ../reports/pacman/regress.json:
          cache: false

  evaluate:
    cmd: >-
      python ../stages/pacman_evaluate.py
      --params params.yaml
      --goals data/horde/goals.parquet
      --uvfa models/uvfa.pt
      --horde models/horde.pt
      --reference models/reference.pt
      --maps data/eval/value_maps.parquet
      --per-pellet ../reports/pacman/per_pellet.csv
      --reach ../reports/pacman/reach.csv
      --metrics ../reports/pacman/metrics.json
      --figure ../reports/pacman/figures/value_maps.png
      --factors-figure ../reports/pacman/figures/state_factors.png
      --uvfa-config models/uvfa.json
      --horde-config models/horde.json
      --reference-config models/reference.json
    deps:
      - ../src/uvfa/__init__.py
      - ../src/uvfa/core/__init__.py
      - ../src/uvfa/core/completion.py
      - ../src/uvfa/core/config.py
      - ../src/uvfa/core/errors.py
      - ../src/uvfa/core/factorise.py
      - ../src/uvfa/core/goals.py
      - ../src/uvfa/core/matrix.py
      - ../src/uvfa/core/mdp.py
      - ../src/uvfa/core/metrics.py
      - ../src/uvfa/core/policy.py
      - ../src/uvfa/core/truth.py
      - ../src/uvfa/core/validate.py
      - ../src/uvfa/data/__init__.py
      - ../src/uvfa/data/experience.py
      - ../src/uvfa/data/io.py
      - ../src/uvfa/data/pacman_log.py
      - ../src/uvfa/envs/__init__.py
      - ../src/uvfa/envs/gridworld.py
      - ../src/uvfa/envs/lava_layouts
      - ../src/uvfa/envs/lavaworld.py
      - ../src/uvfa/envs/ms_pacman.py
      - ../src/uvfa/envs/tabular.py
      - ../src/uvfa/envs/world.py
      - ../src/uvfa/experiments/__init__.py
      - ../src/uvfa/experiments/pacman.py
      - ../src/uvfa/learn/__init__.py
      - ../src/uvfa/learn/bootstrap.py
      - ../src/uvfa/learn/horde.py
      - ../src/uvfa/learn/neural_horde.py
      - ../src/uvfa/learn/supervised.py
      - ../src/uvfa/learn/td.py
      - ../src/uvfa/learn/training.py
      - ../src/uvfa/models/__init__.py
      - ../src/uvfa/models/architectures.py
      - ../src/uvfa/models/networks.py
      - ../src/uvfa/models/reachability.py
      - ../src/uvfa/models/state.py
      - ../src/uvfa/plots/__init__.py
      - ../src/uvfa/plots/pacman.py
      - ../src/uvfa/plots/pipeline.py
      - ../stages/_common.py
      - ../stages/_pacman.py
      - ../stages/pacman_evaluate.py
      - data/horde/goals.parquet
      - models/horde.pt
      - models/horde.json
      - models/reference.pt
      - models/reference.json
      - models/uvfa.pt
      - models/uvfa.json
    params:
      - compute.device
      - compute.threads
      - evaluate.starts
      - evaluate.max_steps
      - evaluate.tau
      - evaluate.seed
      - evaluate.workers
    outs:
      - data/eval/value_maps.parquet
      - ../reports/pacman/per_pellet.csv:
          cache: false
      - ../reports/pacman/reach.csv:
          cache: false
      - ../reports/pacman/figures/value_maps.png:
          cache: false
      - ../reports/pacman/figures/state_factors.png:
          cache: false
    metrics:
      - ../reports/pacman/metrics.json:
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
