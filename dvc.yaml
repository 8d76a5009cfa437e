# The Algorithm 1 pipeline (Schaul et al. 2015) on a gridworld or a LavaWorld (env.name). See README.md for each stage's artefacts.
# Each stage lists the params sections it reads, its paths are passed in its cmd, and its deps cover every
# module it imports; tests/test_dvc_contract.py checks all three, and every stage checks them again when dvc runs it.
stages:
  check_params:
    # the whole params file as a file dep: any edit reruns this check (and only it, when no listed param changed),
    # so a section no stage lists (a misspelt one) fails `dvc repro` instead of passing silently
    cmd: >-
      python stages/check_params.py
      --file params.yaml
      --sections root
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - stages/_common.py
      - stages/check_params.py
      - params.yaml

  env:
    cmd: >-
      python stages/env.py
      --states data/env/states.parquet
      --dynamics data/env/dynamics.parquet
      --observations data/env/observations.parquet
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/pipeline
      - stages/_common.py
      - stages/env.py
      - ${env.layout_file}
    params:
      - env
    outs:
      - data/env/states.parquet
      - data/env/dynamics.parquet
      - data/env/observations.parquet

  generate:
    cmd: >-
      python stages/generate.py
      --out data/experience/transitions.mcap
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/pipeline
      - stages/_common.py
      - stages/generate.py
      - ${env.layout_file}
    params:
      - env
      - generate
    outs:
      - data/experience/transitions.mcap

  horde:
    cmd: >-
      python stages/horde.py
      --transitions data/experience/transitions.mcap
      --states data/env/states.parquet
      --dynamics data/env/dynamics.parquet
      --observations data/env/observations.parquet
      --goals data/horde/goals.parquet
      --demons data/horde/demons.parquet
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/cluster
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - stages/_common.py
      - stages/horde.py
      - data/experience/transitions.mcap
      - data/env/states.parquet
      - data/env/dynamics.parquet
      - data/env/observations.parquet
    params:
      - horde
    outs:
      - data/horde/goals.parquet
      - data/horde/demons.parquet

  truth:
    cmd: >-
      python stages/truth.py
      --states data/env/states.parquet
      --dynamics data/env/dynamics.parquet
      --goals data/horde/goals.parquet
      --q-star data/truth/q_star.parquet
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/pipeline
      - stages/_common.py
      - stages/truth.py
      - data/env/states.parquet
      - data/env/dynamics.parquet
      - data/horde/goals.parquet
    outs:
      - data/truth/q_star.parquet

  matrix:
    cmd: >-
      python stages/matrix.py
      --transitions data/experience/transitions.mcap
      --demons data/horde/demons.parquet
      --out data/matrix/values.parquet
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/pipeline
      - stages/_common.py
      - stages/matrix.py
      - data/experience/transitions.mcap
      - data/horde/demons.parquet
    params:
      - matrix
    outs:
      - data/matrix/values.parquet

  factorise:
    cmd: >-
      python stages/factorise.py
      --matrix data/matrix/values.parquet
      --state-embeddings data/factors/state_embeddings.parquet
      --goal-embeddings data/factors/goal_embeddings.parquet
      --metrics reports/factorise.json
      --singular-values reports/factorise/singular_values.csv
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - stages/_common.py
      - stages/factorise.py
      - data/matrix/values.parquet
    params:
      - factorise
    outs:
      - data/factors/state_embeddings.parquet
      - data/factors/goal_embeddings.parquet
      - reports/factorise/singular_values.csv:
          cache: false
    metrics:
      - reports/factorise.json:
          cache: false

  regress:
    cmd: >-
      python stages/regress.py
      --state-embeddings data/factors/state_embeddings.parquet
      --goal-embeddings data/factors/goal_embeddings.parquet
      --states data/env/states.parquet
      --dynamics data/env/dynamics.parquet
      --model models/uvfa.pt
      --model-config models/uvfa.json
      --loss reports/regress/loss.csv
      --loss-figure reports/figures/regress_loss.png
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - stages/_common.py
      - stages/regress.py
      - data/factors/state_embeddings.parquet
      - data/factors/goal_embeddings.parquet
      - data/env/states.parquet
      - data/env/dynamics.parquet
    params:
      - regress
    outs:
      - models/uvfa.pt
      - models/uvfa.json
      - reports/regress/loss.csv:
          cache: false
      - reports/figures/regress_loss.png:
          cache: false

  evaluate:
    cmd: >-
      python stages/evaluate.py
      --model models/uvfa.pt
      --model-config models/uvfa.json
      --states data/env/states.parquet
      --dynamics data/env/dynamics.parquet
      --q-star data/truth/q_star.parquet
      --goals data/horde/goals.parquet
      --predictions data/eval/predictions.parquet
      --metrics reports/metrics.json
      --floors reports/floors.json
      --per-goal reports/per_goal.csv
      --figures reports/figures
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - stages/_common.py
      - stages/evaluate.py
      - models/uvfa.pt
      - models/uvfa.json
      - data/env/states.parquet
      - data/env/dynamics.parquet
      - data/truth/q_star.parquet
      - data/horde/goals.parquet
    params:
      - evaluate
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
      - reports/floors.json:
          cache: false

  bootstrap:
    cmd: >-
      python stages/bootstrap.py
      --transitions data/experience/transitions.mcap
      --states data/env/states.parquet
      --dynamics data/env/dynamics.parquet
      --q-star data/truth/q_star.parquet
      --model models/bootstrap.pt
      --model-config models/bootstrap.json
      --held-out data/bootstrap/held_out.parquet
      --loss reports/bootstrap/loss.csv
      --metrics reports/bootstrap.json
      --divergence reports/bootstrap/divergence.json
    deps:
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - stages/_common.py
      - stages/bootstrap.py
      - data/experience/transitions.mcap
      - data/env/states.parquet
      - data/env/dynamics.parquet
      - data/truth/q_star.parquet
    params:
      - bootstrap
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
  # the paper-figure experiments (experiments/dvc.yaml writes them): declared here, since DVC reads plots only inside the project whose dvc.yaml declares
  # them, and these CSVs and PNGs live in reports/, outside experiments/ and pacman/
  - fig5_policy_quality:
      template: scatter
      x: rank
      y:
        reports/experiments/fig5_rank/results.csv: policy_quality
  - fig5_mse_hidden:
      template: scatter
      x: rank
      y:
        reports/experiments/fig5_rank/results.csv: mse_hidden
  - fig6_policy_quality:
      template: scatter
      x: sparsity
      y:
        reports/experiments/fig6_sparsity/results.csv: policy_quality
  - fig6_mse_hidden:
      template: scatter
      x: sparsity
      y:
        reports/experiments/fig6_sparsity/results.csv: mse_hidden
  - fig7_policy_quality_test:
      template: scatter
      x: samples
      y:
        reports/experiments/fig7_interpolation/results.csv: policy_quality_test
  - fig8_policy_quality_test:
      template: bar_horizontal
      x: policy_quality_test
      y:
        reports/experiments/fig8_extrapolation/results.csv: seed
  - fig3_mse_test:
      template: scatter
      x: step
      y:
        reports/experiments/fig3_learning_curves/results.csv: mse_test
  - fig3_policy_quality_test:
      template: scatter
      x: step
      y:
        reports/experiments/fig3_learning_curves/results.csv: policy_quality_test
  - fig4_values:
      template: scatter
      x: v_star
      y:
        reports/experiments/fig4_factors/results.csv: v_rank
  - baselines_greedy_quality_train:
      template: scatter
      x: steps
      y:
        reports/experiments/baselines/results.csv: greedy_quality_train
      title: "Baselines: greedy policy quality on training goals against environment steps (method and env columns)"
  - baselines_greedy_quality_held_out:
      template: scatter
      x: steps
      y:
        reports/experiments/baselines/results.csv: greedy_quality_held_out
      title: "Baselines: greedy policy quality on held-out goals against environment steps"
  - reports/experiments/baselines/baselines.png
  - reports/experiments/fig11_bootstrap/fig11_bootstrap.png
  - reports/experiments/fig12_bootstrap/fig12_bootstrap.png
  - reports/experiments/fig12_transfer/fig12_transfer.png
  - reports/experiments/fig13_completion/fig13_completion.png
  - reports/experiments/fig2_embeddings/fig2_embeddings.png
  - reports/experiments/fig3_learning_curves/fig3_learning_curves.png
  - reports/experiments/fig3_learning_curves/lavaworld/fig3_learning_curves.png
  - reports/experiments/fig4_factors/fig4_factors.png
  - reports/experiments/fig5_rank/fig5_rank.png
  - reports/experiments/fig6_sparsity/fig6_sparsity.png
  - reports/experiments/fig7_interpolation/fig7_interpolation.png
  - reports/experiments/fig7_interpolation/lavaworld/fig7_interpolation.png
  - reports/experiments/fig8_extrapolation/fig8_extrapolation.png
  - reports/experiments/fig8_extrapolation/fig8_policy_quality.png
  - reports/experiments/fig9_horde/fig9_horde.png
  - reports/experiments/figD_embeddings/figD_embeddings.png
  - reports/experiments/figD_embeddings/figD_projection.png
  # Ms Pacman (pacman/dvc.yaml writes them): declared here, since DVC reads plots only inside the project whose dvc.yaml declares
  # them, and these CSVs and PNGs live in reports/, outside experiments/ and pacman/
  - pacman_horde_loss:
      x: step
      y:
        reports/pacman/horde/loss.csv: loss
        reports/pacman/reference/loss.csv: loss
      title: TD loss of the training Horde and of the reference Horde
  - pacman_psi_loss:
      x: step
      y:
        reports/pacman/regress/psi_loss.csv: loss
      title: psi regression loss (MSE to psi_hat)
  - pacman_singular_values:
      x: index
      y:
        reports/pacman/factorise/singular_values.csv: singular_value
      title: Singular values of the Ms Pacman matrix M
  - pacman_per_pellet_map_mse:
      template: scatter
      x: pellet
      y:
        reports/pacman/per_pellet.csv: map_mse
      title: Value-map MSE per pellet (UVFA vs demon; split column tells train from test)
  - pacman_reach_rates:
      template: bar_horizontal
      x: rate
      y:
        reports/pacman/reach_rates.csv: policy
      title: Reach rate of the test pellets per policy (rows for ghosts active and frozen; random is the floor)
  - reports/pacman/figures/reach_rates.png
  - reports/pacman/figures/value_maps.png
  - reports/pacman/figures/state_factors.png
