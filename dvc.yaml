# The Algorithm 1 pipeline (Schaul et al. 2015) on a gridworld or a LavaWorld (env.name). See README.md for each stage's artefacts.
# Params are listed key by key so a change reruns only the stages that read it.
stages:
  truth:
    cmd: python stages/truth.py
    deps:
      - stages/truth.py
      - stages/_common.py
      - src/uvfa/config.py
      - src/uvfa/errors.py
      - src/uvfa/goals.py
      - src/uvfa/envs.py
      - src/uvfa/gridworld.py
      - src/uvfa/lavaworld.py
      - src/uvfa/lava_layouts
      - src/uvfa/io.py
      - src/uvfa/truth.py
      - layouts
    params:
      - env.name
      - env.layout_file
      - env.gamma
    outs:
      - data/env/states.parquet
      - data/env/dynamics.parquet
      - data/env/observations.parquet
      - data/truth/q_star.parquet

  generate:
    cmd: python stages/generate.py
    deps:
      - stages/generate.py
      - stages/_common.py
      - src/uvfa/config.py
      - src/uvfa/errors.py
      - src/uvfa/experience.py
      - src/uvfa/goals.py
      - src/uvfa/envs.py
      - src/uvfa/gridworld.py
      - src/uvfa/lavaworld.py
      - src/uvfa/lava_layouts
      - src/uvfa/io.py
      - layouts
    params:
      - env.name
      - env.layout_file
      - env.gamma
      - generate.steps
      - generate.episode_length
      - generate.seed
    outs:
      - data/experience/transitions.mcap

  horde:
    cmd: python stages/horde.py
    deps:
      - stages/horde.py
      - stages/_common.py
      - src/uvfa/config.py
      - src/uvfa/errors.py
      - src/uvfa/experience.py
      - src/uvfa/goals.py
      - src/uvfa/horde.py
      - src/uvfa/neural_horde.py
      - src/uvfa/networks.py
      - src/uvfa/bootstrap.py
      - src/uvfa/training.py
      - src/uvfa/io.py
      - src/uvfa/envs.py
      - src/uvfa/gridworld.py
      - src/uvfa/lavaworld.py
      - src/uvfa/lava_layouts
      - data/experience/transitions.mcap
      - data/env/states.parquet
    params:
      - horde.train_goal_fraction
      - horde.updates
      - horde.lr
      - horde.seed
    outs:
      - data/horde/goals.parquet
      - data/horde/demons.parquet

  matrix:
    cmd: python stages/matrix.py
    deps:
      - stages/matrix.py
      - stages/_common.py
      - src/uvfa/errors.py
      - src/uvfa/experience.py
      - src/uvfa/io.py
      - src/uvfa/matrix.py
      - data/experience/transitions.mcap
      - data/horde/demons.parquet
    outs:
      - data/matrix/values.parquet

  factorise:
    cmd: python stages/factorise.py
    deps:
      - stages/factorise.py
      - stages/_common.py
      - src/uvfa/config.py
      - src/uvfa/errors.py
      - src/uvfa/factorise.py
      - src/uvfa/io.py
      - src/uvfa/matrix.py
      - data/matrix/values.parquet
    params:
      - factorise.rank
    outs:
      - data/factors/state_embeddings.parquet
      - data/factors/goal_embeddings.parquet
      - reports/factorise/singular_values.csv:
          cache: false
    metrics:
      - reports/factorise.json:
          cache: false

  regress:
    cmd: python stages/regress.py
    deps:
      - stages/regress.py
      - stages/_common.py
      - src/uvfa/config.py
      - src/uvfa/errors.py
      - src/uvfa/io.py
      - src/uvfa/networks.py
      - src/uvfa/plots.py
      - src/uvfa/regress.py
      - src/uvfa/envs.py
      - src/uvfa/gridworld.py
      - src/uvfa/lavaworld.py
      - src/uvfa/lava_layouts
      - data/factors/state_embeddings.parquet
      - data/factors/goal_embeddings.parquet
      - data/env/states.parquet
    params:
      - regress.steps
      - regress.lr
      - regress.batch_size
      - regress.hidden
      - regress.state_features
      - regress.goal_features
      - regress.seed
      - regress.device
      - regress.log_every
    outs:
      - models/uvfa.pt
      - models/uvfa.json
      - reports/regress/loss.csv:
          cache: false
      - reports/figures/regress_loss.png:
          cache: false

  evaluate:
    cmd: python stages/evaluate.py
    deps:
      - stages/evaluate.py
      - stages/_common.py
      - src/uvfa/config.py
      - src/uvfa/errors.py
      - src/uvfa/evaluate.py
      - src/uvfa/envs.py
      - src/uvfa/gridworld.py
      - src/uvfa/lavaworld.py
      - src/uvfa/lava_layouts
      - src/uvfa/goals.py
      - src/uvfa/io.py
      - src/uvfa/networks.py
      - src/uvfa/plots.py
      - src/uvfa/policy.py
      - src/uvfa/truth.py
      - models/uvfa.pt
      - models/uvfa.json
      - data/env/states.parquet
      - data/env/dynamics.parquet
      - data/truth/q_star.parquet
      - data/horde/goals.parquet
    params:
      - evaluate.tau
      - evaluate.figure_goals
      - evaluate.device
    outs:
      - data/eval/predictions.parquet
      - reports/per_goal.csv:
          cache: false
      - reports/figures/value_maps.png:
          cache: false
      - reports/figures/embeddings.png:
          cache: false
    metrics:
      - reports/metrics.json:
          cache: false

  bootstrap:
    cmd: python stages/bootstrap.py
    deps:
      - stages/bootstrap.py
      - stages/_common.py
      - src/uvfa/architectures.py
      - src/uvfa/bootstrap.py
      - src/uvfa/bootstrap_experiments.py
      - src/uvfa/config.py
      - src/uvfa/envs.py
      - src/uvfa/errors.py
      - src/uvfa/experience.py
      - src/uvfa/goals.py
      - src/uvfa/gridworld.py
      - src/uvfa/io.py
      - src/uvfa/lavaworld.py
      - src/uvfa/lava_layouts
      - src/uvfa/policy.py
      - src/uvfa/training.py
      - data/experience/transitions.mcap
      - data/env/states.parquet
      - data/env/dynamics.parquet
      - data/truth/q_star.parquet
    params:
      - bootstrap.steps
      - bootstrap.batch_size
      - bootstrap.goal_batch
      - bootstrap.lr
      - bootstrap.target_update_every
      - bootstrap.held_out_fraction
      - bootstrap.h
      - bootstrap.gamma_h
      - bootstrap.rank
      - bootstrap.hidden
      - bootstrap.state_features
      - bootstrap.goal_features
      - bootstrap.tau
      - bootstrap.seed
      - bootstrap.device
      - bootstrap.log_every
    outs:
      - models/bootstrap.pt
      - models/bootstrap.json
      - data/bootstrap/held_out.parquet
      - reports/bootstrap/loss.csv:
          cache: false
    metrics:
      - reports/bootstrap.json:
          cache: false

plots:
  - bootstrap_loss:
      x: step
      y:
        reports/bootstrap/loss.csv: loss
      title: Direct bootstrapping (Equation 1) TD loss
  - regress_loss:
      template: linear
      x: step
      y:
        reports/regress/loss.csv: [phi_loss, psi_loss]
      title: Regression loss of phi and psi onto the target embeddings
  - singular_values:
      x: index
      y:
        reports/factorise/singular_values.csv: singular_value
      title: Singular values of the Horde's value matrix M
  - policy_quality_per_goal:
      template: scatter
      x: goal
      y:
        reports/per_goal.csv: policy_quality
      title: Policy quality per goal (split column tells train from test)
  - reports/figures/value_maps.png
  - reports/figures/embeddings.png
  - reports/figures/regress_loss.png
