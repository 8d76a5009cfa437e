# Ms Pacman (section 5.2, supplement C, Fig. 10): Horde of pellet demons -> matrix -> SVD -> UVFA -> value maps, reach rates.
# A DVC project of its own (dvc init --subdir), so that the root pipeline's `dvc repro` and `dvc status` neither
# parse nor list it. Run with:  make pacman   or   cd pacman && dvc repro   (paper preset: see README.md, "Presets")
# Paths are relative to this folder; params come from params.yaml beside this file, listed key by key so a change
# reruns only the stages that read it. Cached artefacts live under pacman/data and pacman/models (DVC caches only
# outputs inside its project), figures and metrics under reports/pacman.
stages:
  check_params:
    # the whole params file as a file dep: any edit reruns this check (and only it, when no listed param changed),
    # so a section no stage lists (a misspelt one) fails `dvc repro` instead of passing silently
    cmd: >-
      python ../stages/check_params.py
      --file params.yaml
      --sections pacman
    deps:
      - ../stages/_common.py
      - ../stages/check_params.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - params.yaml
  generate:
    cmd: >-
      python ../stages/pacman_generate.py
      --params params.yaml
      --out data/experience.mcap
    deps:
      - ../stages/_common.py
      - ../stages/pacman_generate.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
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
      - ../stages/_common.py
      - ../stages/pacman_horde.py
      - src/uvfa/__init__.py
      - src/uvfa/cluster
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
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
      - horde.workers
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
      - ../stages/_common.py
      - ../stages/pacman_horde.py
      - src/uvfa/__init__.py
      - src/uvfa/cluster
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - data/experience.mcap
      - data/horde/goals.parquet
    params:
      - compute.device
      - compute.threads
      - horde.demons
      - horde.tabular_updates
      - horde.tabular_lr
      - horde.workers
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
      - ../stages/_common.py
      - ../stages/pacman_matrix.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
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
      - ../stages/_common.py
      - ../stages/factorise.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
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
      - ../stages/_common.py
      - ../stages/pacman_regress.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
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
      --reach-rates ../reports/pacman/reach_rates.csv
      --reach-figure ../reports/pacman/figures/reach_rates.png
      --metrics ../reports/pacman/metrics.json
      --figure ../reports/pacman/figures/value_maps.png
      --factors-figure ../reports/pacman/figures/state_factors.png
      --uvfa-config models/uvfa.json
      --horde-config models/horde.json
      --reference-config models/reference.json
    deps:
      - ../stages/_common.py
      - ../stages/pacman_evaluate.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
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
      - ../reports/pacman/reach_rates.csv:
          cache: false
      - ../reports/pacman/figures/reach_rates.png:
          cache: false
      - ../reports/pacman/figures/value_maps.png:
          cache: false
      - ../reports/pacman/figures/state_factors.png:
          cache: false
    metrics:
      - ../reports/pacman/metrics.json:
          cache: false
