# The paper's four-rooms figures as cached sweeps (issue: supervised UVFAs, sections 3-4).
# Run one with:  dvc repro experiments/dvc.yaml:<name>   (or make <name>)
# Every stage runs from the repository root (wdir: ..). Sweep lists come from experiments/params.yaml;
# each value is its own stage (cell), so widening a list runs only the new cells and the report.
stages:
  fig5_rank_cell:
    matrix:
      rank: ${fig5_rank.ranks}
    wdir: ..
    cmd: python stages/experiment_cell.py fig5_rank --value ${item.rank} --out reports/experiments/fig5_rank/cells/rank_${item.rank}.csv
    deps:
      - stages/experiment_cell.py
      - stages/_common.py
      - src/uvfa/experiments.py
      - src/uvfa/completion.py
      - src/uvfa/supervised.py
      - src/uvfa/factorise.py
      - src/uvfa/policy.py
      - data/env/states.parquet
      - data/env/dynamics.parquet
      - data/truth/q_star.parquet
    params:
      - experiments/params.yaml:
          - fig5_rank.sparsity
          - fig5_rank.seeds
          - fig5_rank.method
          - fig5_rank.iterations
          - fig5_rank.tau
    outs:
      - reports/experiments/fig5_rank/cells/rank_${item.rank}.csv:
          cache: false
  fig5_rank:
    wdir: ..
    cmd: python stages/experiment_report.py fig5_rank
    params:
      - experiments/params.yaml:
          - fig5_rank.ranks
    deps:
      - stages/experiment_report.py
      - src/uvfa/experiment_plots.py
      - reports/experiments/fig5_rank/cells
    outs:
      - reports/experiments/fig5_rank/results.csv:
          cache: false
      - reports/experiments/fig5_rank/fig5_rank.png:
          cache: false

  fig6_sparsity_cell:
    matrix:
      sparsity: ${fig6_sparsity.sparsities}
    wdir: ..
    cmd: python stages/experiment_cell.py fig6_sparsity --value ${item.sparsity} --out reports/experiments/fig6_sparsity/cells/sparsity_${item.sparsity}.csv
    deps:
      - stages/experiment_cell.py
      - stages/_common.py
      - src/uvfa/experiments.py
      - src/uvfa/completion.py
      - src/uvfa/supervised.py
      - src/uvfa/factorise.py
      - src/uvfa/policy.py
      - data/env/states.parquet
      - data/env/dynamics.parquet
      - data/truth/q_star.parquet
    params:
      - experiments/params.yaml:
          - fig6_sparsity.rank
          - fig6_sparsity.seeds
          - fig6_sparsity.method
          - fig6_sparsity.iterations
          - fig6_sparsity.tau
    outs:
      - reports/experiments/fig6_sparsity/cells/sparsity_${item.sparsity}.csv:
          cache: false
  fig6_sparsity:
    wdir: ..
    cmd: python stages/experiment_report.py fig6_sparsity
    params:
      - experiments/params.yaml:
          - fig6_sparsity.sparsities
    deps:
      - stages/experiment_report.py
      - src/uvfa/experiment_plots.py
      - reports/experiments/fig6_sparsity/cells
    outs:
      - reports/experiments/fig6_sparsity/results.csv:
          cache: false
      - reports/experiments/fig6_sparsity/fig6_sparsity.png:
          cache: false

  fig4_factors:
    wdir: ..
    cmd: python stages/experiment_report.py fig4_factors
    deps:
      - stages/experiment_report.py
      - stages/_common.py
      - src/uvfa/experiments.py
      - src/uvfa/experiment_plots.py
      - src/uvfa/factorise.py
      - data/env/states.parquet
      - data/env/dynamics.parquet
      - data/truth/q_star.parquet
    params:
      - experiments/params.yaml:
          - fig4_factors
    outs:
      - reports/experiments/fig4_factors/results.csv:
          cache: false
      - reports/experiments/fig4_factors/factors.csv:
          cache: false
      - reports/experiments/fig4_factors/fig4_factors.png:
          cache: false

  fig7_interpolation_cell:
    matrix:
      samples: ${fig7_interpolation.samples}
    wdir: ..
    cmd: python stages/experiment_cell.py fig7_interpolation --value ${item.samples} --out reports/experiments/fig7_interpolation/cells/samples_${item.samples}.csv
    deps: &neural_deps
      - stages/experiment_cell.py
      - stages/_common.py
      - src/uvfa/experiments.py
      - src/uvfa/architectures.py
      - src/uvfa/training.py
      - src/uvfa/networks.py
      - src/uvfa/supervised.py
      - src/uvfa/factorise.py
      - src/uvfa/policy.py
      - src/uvfa/horde.py
      - data/env/states.parquet
      - data/env/dynamics.parquet
      - data/truth/q_star.parquet
    params:
      - experiments/params.yaml:
          - fig7_interpolation.train_goal_fraction
          - fig7_interpolation.rank
          - fig7_interpolation.seeds
          - fig7_interpolation.state_features
          - fig7_interpolation.goal_features
          - fig7_interpolation.lr
          - fig7_interpolation.batch_size
          - fig7_interpolation.hidden
          - fig7_interpolation.tau
    outs:
      - reports/experiments/fig7_interpolation/cells/samples_${item.samples}.csv:
          cache: false
  fig7_interpolation:
    wdir: ..
    cmd: python stages/experiment_report.py fig7_interpolation
    params:
      - experiments/params.yaml:
          - fig7_interpolation.samples
    deps:
      - stages/experiment_report.py
      - src/uvfa/experiment_plots.py
      - reports/experiments/fig7_interpolation/cells
    outs:
      - reports/experiments/fig7_interpolation/results.csv:
          cache: false
      - reports/experiments/fig7_interpolation/fig7_interpolation.png:
          cache: false

  fig8_extrapolation_cell:
    matrix:
      seed: ${fig8_extrapolation.seeds}
    wdir: ..
    cmd: python stages/experiment_cell.py fig8_extrapolation --value ${item.seed} --out reports/experiments/fig8_extrapolation/cells/seed_${item.seed}.csv --values-out reports/experiments/fig8_extrapolation/cells/seed_${item.seed}_values.csv
    deps: *neural_deps
    params:
      - experiments/params.yaml:
          - fig8_extrapolation.test_room
          - fig8_extrapolation.arch
          - fig8_extrapolation.features
          - fig8_extrapolation.rank
          - fig8_extrapolation.steps
          - fig8_extrapolation.fine_tune_steps
          - fig8_extrapolation.lr
          - fig8_extrapolation.batch_size
          - fig8_extrapolation.hidden
          - fig8_extrapolation.tau
          - fig8_extrapolation.figure_goals
    outs:
      - reports/experiments/fig8_extrapolation/cells/seed_${item.seed}.csv:
          cache: false
      - reports/experiments/fig8_extrapolation/cells/seed_${item.seed}_values.csv:
          cache: false
  fig8_extrapolation:
    wdir: ..
    cmd: python stages/experiment_report.py fig8_extrapolation
    params:
      - experiments/params.yaml:
          - fig8_extrapolation.seeds
    deps:
      - stages/experiment_report.py
      - stages/_common.py
      - src/uvfa/experiment_plots.py
      - src/uvfa/plots.py
      - reports/experiments/fig8_extrapolation/cells
      - data/env/states.parquet
      - data/env/dynamics.parquet
      - data/truth/q_star.parquet
    outs:
      - reports/experiments/fig8_extrapolation/results.csv:
          cache: false
      - reports/experiments/fig8_extrapolation/fig8_extrapolation.png:
          cache: false
    metrics:
      - reports/experiments/fig8_extrapolation/summary.json:
          cache: false

  fig3_learning_curves_cell:
    matrix:
      method: ${fig3_learning_curves.methods}
    wdir: ..
    cmd: python stages/experiment_cell.py fig3_learning_curves --value ${item.method} --out reports/experiments/fig3_learning_curves/cells/${item.method}.csv --timings-out reports/experiments/fig3_learning_curves/cells/${item.method}_timings.csv
    deps: *neural_deps
    params:
      - experiments/params.yaml:
          - fig3_learning_curves.train_goal_fraction
          - fig3_learning_curves.rank
          - fig3_learning_curves.seeds
          - fig3_learning_curves.steps
          - fig3_learning_curves.eval_every
          - fig3_learning_curves.state_features
          - fig3_learning_curves.goal_features
          - fig3_learning_curves.lr
          - fig3_learning_curves.batch_size
          - fig3_learning_curves.hidden
          - fig3_learning_curves.tau
    outs:
      - reports/experiments/fig3_learning_curves/cells/${item.method}.csv:
          cache: false
      - reports/experiments/fig3_learning_curves/cells/${item.method}_timings.csv:
          cache: false
  fig3_learning_curves:
    wdir: ..
    cmd: python stages/experiment_report.py fig3_learning_curves
    params:
      - experiments/params.yaml:
          - fig3_learning_curves.methods
    deps:
      - stages/experiment_report.py
      - src/uvfa/experiment_plots.py
      - reports/experiments/fig3_learning_curves/cells
    outs:
      - reports/experiments/fig3_learning_curves/results.csv:
          cache: false
      - reports/experiments/fig3_learning_curves/timings.csv:
          cache: false
      - reports/experiments/fig3_learning_curves/fig3_learning_curves.png:
          cache: false

plots:
  - fig5_policy_quality:
      template: scatter
      x: rank
      y:
        ../reports/experiments/fig5_rank/results.csv: policy_quality
  - fig5_mse_hidden:
      template: scatter
      x: rank
      y:
        ../reports/experiments/fig5_rank/results.csv: mse_hidden
  - fig6_policy_quality:
      template: scatter
      x: sparsity
      y:
        ../reports/experiments/fig6_sparsity/results.csv: policy_quality
  - fig6_mse_hidden:
      template: scatter
      x: sparsity
      y:
        ../reports/experiments/fig6_sparsity/results.csv: mse_hidden
  - fig7_policy_quality_test:
      template: scatter
      x: samples
      y:
        ../reports/experiments/fig7_interpolation/results.csv: policy_quality_test
  - fig8_policy_quality_test:
      template: bar_horizontal
      x: policy_quality_test
      y:
        ../reports/experiments/fig8_extrapolation/results.csv: seed
  - fig3_mse_test:
      template: scatter
      x: step
      y:
        ../reports/experiments/fig3_learning_curves/results.csv: mse_test
  - fig3_policy_quality_test:
      template: scatter
      x: step
      y:
        ../reports/experiments/fig3_learning_curves/results.csv: policy_quality_test
  - fig4_values:
      template: scatter
      x: v_star
      y:
        ../reports/experiments/fig4_factors/results.csv: v_rank
