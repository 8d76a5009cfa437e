# The paper's figures as cached sweeps: a DVC project of its own (dvc init --subdir), so that the root
# pipeline's `dvc repro` and `dvc status` neither parse nor list these cells. Run one figure with
#   make <name>     or     cd experiments && dvc repro <name>
# Every stage builds its own world and ground truth (no root artefact). Paths are relative to this folder; every output
# lands where it always did (../reports/experiments/...). Sweep lists come from params.yaml beside this
# file; each value is its own stage (cell), so widening a list runs only the new cells and the report.
stages:
  check_params:
    # the whole params file as a file dep: any edit reruns this check (and only it, when no listed param changed),
    # so a section no stage lists (a misspelt one) fails `dvc repro` instead of passing silently
    cmd: >-
      python ../stages/check_experiment_params.py
      --file params.yaml
    deps:
      - ../stages/_common.py
      - ../stages/check_experiment_params.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - params.yaml
  fig5_rank_cell:
    matrix:
      rank: ${fig5_rank.ranks}
    cmd: >-
      python ../stages/cell.py fig5_rank
      --params params.yaml
      --value ${item.rank}
      --out ../reports/experiments/fig5_rank/cells/rank_${item.rank}.csv
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/cell.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ${fig5_rank.layout_file}
    params:
      - fig5_rank.envs
      - fig5_rank.layout_file
      - fig5_rank.gamma
      - fig5_rank.forms
      - fig5_rank.lava_goals
      - fig5_rank.sparsity
      - fig5_rank.seeds
      - fig5_rank.method
      - fig5_rank.iterations
      - fig5_rank.ridge
      - fig5_rank.steps
      - fig5_rank.tau
    outs:
      - ../reports/experiments/fig5_rank/cells/rank_${item.rank}.csv:
          cache: false
  fig5_rank:
    cmd: >-
      python ../stages/report.py fig5_rank
      --params params.yaml
      --root ../reports/experiments
    params:
      - fig5_rank.ranks
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ../reports/experiments/fig5_rank/cells
    outs:
      - ../reports/experiments/fig5_rank/results.csv:
          cache: false
      - ../reports/experiments/fig5_rank/fig5_rank.png:
          cache: false

  fig6_sparsity_cell:
    matrix:
      sparsity: ${fig6_sparsity.sparsities}
    cmd: >-
      python ../stages/cell.py fig6_sparsity
      --params params.yaml
      --value ${item.sparsity}
      --out ../reports/experiments/fig6_sparsity/cells/sparsity_${item.sparsity}.csv
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/cell.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ${fig6_sparsity.layout_file}
    params:
      - fig6_sparsity.envs
      - fig6_sparsity.layout_file
      - fig6_sparsity.gamma
      - fig6_sparsity.forms
      - fig6_sparsity.lava_goals
      - fig6_sparsity.rank
      - fig6_sparsity.seeds
      - fig6_sparsity.method
      - fig6_sparsity.iterations
      - fig6_sparsity.ridge
      - fig6_sparsity.steps
      - fig6_sparsity.tau
    outs:
      - ../reports/experiments/fig6_sparsity/cells/sparsity_${item.sparsity}.csv:
          cache: false
  fig6_sparsity:
    cmd: >-
      python ../stages/report.py fig6_sparsity
      --params params.yaml
      --root ../reports/experiments
    params:
      - fig6_sparsity.sparsities
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ../reports/experiments/fig6_sparsity/cells
    outs:
      - ../reports/experiments/fig6_sparsity/results.csv:
          cache: false
      - ../reports/experiments/fig6_sparsity/fig6_sparsity.png:
          cache: false

  fig4_factors:
    cmd: >-
      python ../stages/report.py fig4_factors
      --params params.yaml
      --root ../reports/experiments
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ${fig4_factors.layout_file}
    params:
      - fig4_factors
    outs:
      - ../reports/experiments/fig4_factors/results.csv:
          cache: false
      - ../reports/experiments/fig4_factors/factors.csv:
          cache: false
      - ../reports/experiments/fig4_factors/fig4_factors.png:
          cache: false

  fig7_interpolation_cell:
    matrix:
      arch: ${fig7_interpolation.archs}
    cmd: >-
      python ../stages/cell.py fig7_interpolation
      --params params.yaml
      --value ${item.arch}
      --out ../reports/experiments/fig7_interpolation/cells/${item.arch}.csv
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/cell.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ${fig7_interpolation.layout_file}
    params:
      - fig7_interpolation.env
      - fig7_interpolation.layout_file
      - fig7_interpolation.gamma
      - fig7_interpolation.lava_goals
      - fig7_interpolation.forms
      - fig7_interpolation.samples
      - fig7_interpolation.train_goal_fraction
      - fig7_interpolation.rank
      - fig7_interpolation.seeds
      - fig7_interpolation.state_features
      - fig7_interpolation.goal_features
      - fig7_interpolation.shared_features
      - fig7_interpolation.lr
      - fig7_interpolation.batch_size
      - fig7_interpolation.hidden
      - fig7_interpolation.tau
    outs:
      - ../reports/experiments/fig7_interpolation/cells/${item.arch}.csv:
          cache: false
  fig7_interpolation:
    cmd: >-
      python ../stages/report.py fig7_interpolation
      --params params.yaml
      --root ../reports/experiments
    params:
      - fig7_interpolation.archs
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ../reports/experiments/fig7_interpolation/cells
    outs:
      - ../reports/experiments/fig7_interpolation/results.csv:
          cache: false
      - ../reports/experiments/fig7_interpolation/fig7_interpolation.png:
          cache: false

  fig8_extrapolation_cell:
    matrix:
      seed: ${fig8_extrapolation.seeds}
    cmd: >-
      python ../stages/cell.py fig8_extrapolation
      --params params.yaml
      --value ${item.seed}
      --out ../reports/experiments/fig8_extrapolation/cells/seed_${item.seed}.csv
      --values-out ../reports/experiments/fig8_extrapolation/cells/seed_${item.seed}_values.csv
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/cell.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ${fig8_extrapolation.layout_file}
    params:
      - fig8_extrapolation.env
      - fig8_extrapolation.layout_file
      - fig8_extrapolation.gamma
      - fig8_extrapolation.lava_goals
      - fig8_extrapolation.test_room
      - fig8_extrapolation.arch
      - fig8_extrapolation.forms
      - fig8_extrapolation.features
      - fig8_extrapolation.goal_set_features
      - fig8_extrapolation.rank
      - fig8_extrapolation.steps
      - fig8_extrapolation.fine_tune_steps
      - fig8_extrapolation.lr
      - fig8_extrapolation.fine_tune_lr
      - fig8_extrapolation.batch_size
      - fig8_extrapolation.hidden
      - fig8_extrapolation.tau
      - fig8_extrapolation.figure_goals
    outs:
      - ../reports/experiments/fig8_extrapolation/cells/seed_${item.seed}.csv:
          cache: false
      - ../reports/experiments/fig8_extrapolation/cells/seed_${item.seed}_values.csv:
          cache: false
  fig8_extrapolation:
    cmd: >-
      python ../stages/report.py fig8_extrapolation
      --params params.yaml
      --root ../reports/experiments
    params:
      - fig8_extrapolation.seeds
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ../reports/experiments/fig8_extrapolation/cells
    outs:
      - ../reports/experiments/fig8_extrapolation/results.csv:
          cache: false
      - ../reports/experiments/fig8_extrapolation/fig8_extrapolation.png:
          cache: false
      - ../reports/experiments/fig8_extrapolation/fig8_policy_quality.png:
          cache: false
    metrics:
      - ../reports/experiments/fig8_extrapolation/summary.json:
          cache: false

  fig3_learning_curves_cell:
    matrix:
      method: ${fig3_learning_curves.methods}
    cmd: >-
      python ../stages/cell.py fig3_learning_curves
      --params params.yaml
      --value ${item.method}
      --out ../reports/experiments/fig3_learning_curves/cells/${item.method}.csv
      --timings-out ../reports/experiments/fig3_learning_curves/cells/${item.method}_timings.csv
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/cell.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ${fig3_learning_curves.layout_file}
    params:
      - fig3_learning_curves.env
      - fig3_learning_curves.layout_file
      - fig3_learning_curves.gamma
      - fig3_learning_curves.lava_goals
      - fig3_learning_curves.forms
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
      - ../reports/experiments/fig3_learning_curves/cells/${item.method}.csv:
          cache: false
      - ../reports/experiments/fig3_learning_curves/cells/${item.method}_timings.csv:
          cache: false
  fig3_learning_curves:
    cmd: >-
      python ../stages/report.py fig3_learning_curves
      --params params.yaml
      --root ../reports/experiments
    params:
      - fig3_learning_curves.methods
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ../reports/experiments/fig3_learning_curves/cells
    outs:
      - ../reports/experiments/fig3_learning_curves/results.csv:
          cache: false
      - ../reports/experiments/fig3_learning_curves/timings.csv:
          cache: false
      - ../reports/experiments/fig3_learning_curves/fig3_learning_curves.png:
          cache: false


  # ---- experiments that build their own environment (stages/cell.py, stages/report.py) ----
  fig2_embeddings:
    cmd: >-
      python ../stages/report.py fig2_embeddings
      --params params.yaml
      --root ../reports/experiments
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
    params:
      - fig2_embeddings.env
      - fig2_embeddings.gamma
      - fig2_embeddings.rank
      - fig2_embeddings.perplexity
      - fig2_embeddings.tsne_iterations
      - fig2_embeddings.tsne_seed
    outs:
      - ../reports/experiments/fig2_embeddings/results.csv:
          cache: false
      - ../reports/experiments/fig2_embeddings/fig2_embeddings.png:
          cache: false
  fig13_completion:
    cmd: >-
      python ../stages/report.py fig13_completion
      --params params.yaml
      --root ../reports/experiments
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ${fig13_completion.layout_file}
    params:
      - fig13_completion.env
      - fig13_completion.layout_file
      - fig13_completion.gamma
      - fig13_completion.form
      - fig13_completion.lava_goals
      - fig13_completion.rank
      - fig13_completion.sparsity
      - fig13_completion.method
      - fig13_completion.iterations
      - fig13_completion.ridge
      - fig13_completion.steps
      - fig13_completion.seed
      - fig13_completion.tau
    outs:
      - ../reports/experiments/fig13_completion/results.csv:
          cache: false
      - ../reports/experiments/fig13_completion/fig13_completion.png:
          cache: false
      - ../reports/experiments/fig13_completion/summary.json:
          cache: false
  lava_fig3_learning_curves_cell:
    matrix:
      method: ${lava_fig3_learning_curves.methods}
    cmd: >-
      python ../stages/cell.py lava_fig3_learning_curves
      --params params.yaml
      --value ${item.method}
      --out ../reports/experiments/fig3_learning_curves/lavaworld/cells/${item.method}.csv
      --timings-out ../reports/experiments/fig3_learning_curves/lavaworld/cells/${item.method}_timings.csv
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/cell.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ${lava_fig3_learning_curves.layout_file}
    params:
      - lava_fig3_learning_curves.env
      - lava_fig3_learning_curves.gamma
      - lava_fig3_learning_curves.train_goal_fraction
      - lava_fig3_learning_curves.rank
      - lava_fig3_learning_curves.seeds
      - lava_fig3_learning_curves.steps
      - lava_fig3_learning_curves.eval_every
      - lava_fig3_learning_curves.lr
      - lava_fig3_learning_curves.batch_size
      - lava_fig3_learning_curves.hidden
      - lava_fig3_learning_curves.tau
      - lava_fig3_learning_curves.layout_file
      - lava_fig3_learning_curves.forms
      - lava_fig3_learning_curves.features
      - lava_fig3_learning_curves.goal_set_features
      - lava_fig3_learning_curves.lava_goals
    outs:
      - ../reports/experiments/fig3_learning_curves/lavaworld/cells/${item.method}.csv:
          cache: false
      - ../reports/experiments/fig3_learning_curves/lavaworld/cells/${item.method}_timings.csv:
          cache: false
  lava_fig3_learning_curves:
    cmd: >-
      python ../stages/report.py lava_fig3_learning_curves
      --params params.yaml
      --root ../reports/experiments
    params:
      - lava_fig3_learning_curves.methods
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ../reports/experiments/fig3_learning_curves/lavaworld/cells
    outs:
      - ../reports/experiments/fig3_learning_curves/lavaworld/results.csv:
          cache: false
      - ../reports/experiments/fig3_learning_curves/lavaworld/fig3_learning_curves.png:
          cache: false
      - ../reports/experiments/fig3_learning_curves/lavaworld/timings.csv:
          cache: false
  lava_fig7_interpolation_cell:
    matrix:
      samples: ${lava_fig7_interpolation.samples}
    cmd: >-
      python ../stages/cell.py lava_fig7_interpolation
      --params params.yaml
      --value ${item.samples}
      --out ../reports/experiments/fig7_interpolation/lavaworld/cells/samples_${item.samples}.csv
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/cell.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ${lava_fig7_interpolation.layout_file}
    params:
      - lava_fig7_interpolation.env
      - lava_fig7_interpolation.gamma
      - lava_fig7_interpolation.train_goal_fraction
      - lava_fig7_interpolation.rank
      - lava_fig7_interpolation.seeds
      - lava_fig7_interpolation.lr
      - lava_fig7_interpolation.batch_size
      - lava_fig7_interpolation.hidden
      - lava_fig7_interpolation.tau
      - lava_fig7_interpolation.layout_file
      - lava_fig7_interpolation.archs
      - lava_fig7_interpolation.forms
      - lava_fig7_interpolation.features
      - lava_fig7_interpolation.goal_set_features
      - lava_fig7_interpolation.lava_goals
      - lava_fig7_interpolation.fine_tune_steps
    outs:
      - ../reports/experiments/fig7_interpolation/lavaworld/cells/samples_${item.samples}.csv:
          cache: false
  lava_fig7_interpolation:
    cmd: >-
      python ../stages/report.py lava_fig7_interpolation
      --params params.yaml
      --root ../reports/experiments
    params:
      - lava_fig7_interpolation.samples
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ../reports/experiments/fig7_interpolation/lavaworld/cells
    outs:
      - ../reports/experiments/fig7_interpolation/lavaworld/results.csv:
          cache: false
      - ../reports/experiments/fig7_interpolation/lavaworld/fig7_interpolation.png:
          cache: false
  fig9_horde_cell:
    matrix:
      b1: ${fig9_horde.b1}
    cmd: >-
      python ../stages/cell.py fig9_horde
      --params params.yaml
      --value ${item.b1}
      --out ../reports/experiments/fig9_horde/cells/b1_${item.b1}.csv
    deps: &id001
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/cell.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
    params:
      - fig9_horde.env
      - fig9_horde.goal_set_features
      - fig9_horde.gamma
      - fig9_horde.episode_length
      - fig9_horde.n_demons
      - fig9_horde.test_goals
      - fig9_horde.b2
      - fig9_horde.horde_lr
      - fig9_horde.rank
      - fig9_horde.balance
      - fig9_horde.b3_min
      - fig9_horde.b3_max
      - fig9_horde.b3_points
      - fig9_horde.seeds
      - fig9_horde.lr
      - fig9_horde.batch_size
      - fig9_horde.hidden
      - fig9_horde.tau
    outs:
      - ../reports/experiments/fig9_horde/cells/b1_${item.b1}.csv:
          cache: false
  fig9_horde:
    cmd: >-
      python ../stages/report.py fig9_horde
      --params params.yaml
      --root ../reports/experiments
    params:
      - fig9_horde.b1
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ../reports/experiments/fig9_horde/cells
    outs:
      - ../reports/experiments/fig9_horde/results.csv:
          cache: false
      - ../reports/experiments/fig9_horde/fig9_horde.png:
          cache: false
  fig11_bootstrap_cell:
    matrix:
      fraction: ${fig11_bootstrap.held_out_fractions}
    cmd: >-
      python ../stages/cell.py fig11_bootstrap
      --params params.yaml
      --value ${item.fraction}
      --out ../reports/experiments/fig11_bootstrap/cells/fraction_${item.fraction}.csv
    deps: *id001
    params:
      - fig11_bootstrap.seeds
      - fig11_bootstrap.layout
      - fig11_bootstrap.goal_set_features
      - fig11_bootstrap.gamma
      - fig11_bootstrap.models
      - fig11_bootstrap.arch
      - fig11_bootstrap.h
      - fig11_bootstrap.rank
      - fig11_bootstrap.hidden
      - fig11_bootstrap.steps
      - fig11_bootstrap.batch_size
      - fig11_bootstrap.goal_batch
      - fig11_bootstrap.lr
      - fig11_bootstrap.target_update_every
      - fig11_bootstrap.history_steps
      - fig11_bootstrap.episode_length
      - fig11_bootstrap.tau
      - fig11_bootstrap.compiled
    outs:
      - ../reports/experiments/fig11_bootstrap/cells/fraction_${item.fraction}.csv:
          cache: false
  fig11_bootstrap:
    cmd: >-
      python ../stages/report.py fig11_bootstrap
      --params params.yaml
      --root ../reports/experiments
    params:
      - fig11_bootstrap.held_out_fractions
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ../reports/experiments/fig11_bootstrap/cells
    outs:
      - ../reports/experiments/fig11_bootstrap/results.csv:
          cache: false
      - ../reports/experiments/fig11_bootstrap/fig11_bootstrap.png:
          cache: false
  fig12_transfer_cell:
    matrix:
      seed: ${fig12_transfer.seeds}
    cmd: >-
      python ../stages/cell.py fig12_transfer
      --params params.yaml
      --value ${item.seed}
      --out ../reports/experiments/fig12_transfer/cells/seed_${item.seed}.csv
      --model-out ../models/experiments/fig12_transfer/pretrained_seed_${item.seed}.pt
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/cell.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ${fig12_transfer.layout_file}
    params:
      - fig12_transfer.env
      - fig12_transfer.layout_file
      - fig12_transfer.gamma
      - fig12_transfer.form
      - fig12_transfer.arch
      - fig12_transfer.features
      - fig12_transfer.goal_set_features
      - fig12_transfer.lava_goals
      - fig12_transfer.train_goal_fraction
      - fig12_transfer.rank
      - fig12_transfer.pretrain_steps
      - fig12_transfer.max_samples
      - fig12_transfer.points_per_decade
      - fig12_transfer.lr
      - fig12_transfer.transfer_lr
      - fig12_transfer.batch_size
      - fig12_transfer.hidden
      - fig12_transfer.tau
    outs:
      - ../reports/experiments/fig12_transfer/cells/seed_${item.seed}.csv:
          cache: false
      - ../models/experiments/fig12_transfer/pretrained_seed_${item.seed}.pt:
          cache: false
  fig12_transfer:
    cmd: >-
      python ../stages/report.py fig12_transfer
      --params params.yaml
      --root ../reports/experiments
    params:
      - fig12_transfer.seeds
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ../reports/experiments/fig12_transfer/cells
    outs:
      - ../reports/experiments/fig12_transfer/results.csv:
          cache: false
      - ../reports/experiments/fig12_transfer/fig12_transfer.png:
          cache: false
  fig12_bootstrap_cell:
    matrix:
      seed: ${fig12_bootstrap.seeds}
    cmd: >-
      python ../stages/cell.py fig12_bootstrap
      --params params.yaml
      --value ${item.seed}
      --out ../reports/experiments/fig12_bootstrap/cells/seed_${item.seed}.csv
      --model-out ../models/experiments/fig12_bootstrap/pretrained_seed_${item.seed}.pt
    deps: *id001
    params:
      - fig12_bootstrap.layout
      - fig12_bootstrap.goal_set_features
      - fig12_bootstrap.gamma
      - fig12_bootstrap.train_goal_fraction
      - fig12_bootstrap.arch
      - fig12_bootstrap.h
      - fig12_bootstrap.rank
      - fig12_bootstrap.hidden
      - fig12_bootstrap.pretrain_steps
      - fig12_bootstrap.max_samples
      - fig12_bootstrap.points_per_decade
      - fig12_bootstrap.batch_size
      - fig12_bootstrap.goal_batch
      - fig12_bootstrap.lr
      - fig12_bootstrap.target_update_every
      - fig12_bootstrap.history_steps
      - fig12_bootstrap.episode_length
      - fig12_bootstrap.tau
    outs:
      - ../reports/experiments/fig12_bootstrap/cells/seed_${item.seed}.csv:
          cache: false
      - ../models/experiments/fig12_bootstrap/pretrained_seed_${item.seed}.pt:
          cache: false
  fig12_bootstrap:
    cmd: >-
      python ../stages/report.py fig12_bootstrap
      --params params.yaml
      --root ../reports/experiments
    params:
      - fig12_bootstrap.seeds
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ../reports/experiments/fig12_bootstrap/cells
    outs:
      - ../reports/experiments/fig12_bootstrap/results.csv:
          cache: false
      - ../reports/experiments/fig12_bootstrap/fig12_bootstrap.png:
          cache: false
  figD_embeddings_cell:
    matrix:
      run: ${figD_embeddings.runs}
    cmd: >-
      python ../stages/cell.py figD_embeddings
      --params params.yaml
      --value ${item.run}
      --out ../reports/experiments/figD_embeddings/cells/${item.run}.csv
      --extras-out ../reports/experiments/figD_embeddings/cells/${item.run}_projection.csv
    deps: *id001
    params:
      - figD_embeddings.seeds
      - figD_embeddings.gamma
      - figD_embeddings.rank
      - figD_embeddings.hidden
      - figD_embeddings.steps
      - figD_embeddings.eval_every
      - figD_embeddings.batch_size
      - figD_embeddings.goal_batch
      - figD_embeddings.lr
      - figD_embeddings.target_update_every
      - figD_embeddings.history_steps
      - figD_embeddings.episode_length
      - figD_embeddings.grid_features
      - figD_embeddings.goal_set_features
      - figD_embeddings.inputs
      - figD_embeddings.lr_decay_from
      - figD_embeddings.lr_final
      - figD_embeddings.lava_goals
      - figD_embeddings.tau
    outs:
      - ../reports/experiments/figD_embeddings/cells/${item.run}.csv:
          cache: false
      - ../reports/experiments/figD_embeddings/cells/${item.run}_projection.csv:
          cache: false
  figD_embeddings:
    cmd: >-
      python ../stages/report.py figD_embeddings
      --params params.yaml
      --root ../reports/experiments
    params:
      - figD_embeddings.runs
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ../reports/experiments/figD_embeddings/cells
    outs:
      - ../reports/experiments/figD_embeddings/results.csv:
          cache: false
      - ../reports/experiments/figD_embeddings/figD_embeddings.png:
          cache: false
      - ../reports/experiments/figD_embeddings/projection.csv:
          cache: false
      - ../reports/experiments/figD_embeddings/figD_projection.png:
          cache: false
  baselines_cell:
    matrix:
      run: ${baselines.runs}
      seed: ${baselines.seeds}
    cmd: >-
      python ../stages/cell.py baselines
      --params params.yaml
      --value ${item.run}-${item.seed}
      --out ../reports/experiments/baselines/cells/${item.run}-${item.seed}.csv
      --timings-out ../reports/experiments/baselines/cells/${item.run}-${item.seed}_timings.csv
    deps: *id001
    params:
      - baselines.steps
      - baselines.gamma
      - baselines.train_goal_fraction
      - baselines.episode_length
      - baselines.state_features
      - baselines.goal_features
      - baselines.tau
      - baselines.horde_updates
      - baselines.horde_lr
      - baselines.rank
      - baselines.regress_steps
      - baselines.regress_lr
      - baselines.regress_batch_size
      - baselines.hidden
      - baselines.boot_steps
      - baselines.boot_batch_size
      - baselines.boot_goal_batch
      - baselines.boot_lr
      - baselines.boot_rank
      - baselines.dqn_lr
      - baselines.dqn_buffer_size
      - baselines.dqn_learning_starts
      - baselines.dqn_batch_size
      - baselines.dqn_train_freq
      - baselines.dqn_target_update_interval
      - baselines.dqn_exploration_fraction
      - baselines.dqn_exploration_final_eps
      - baselines.dqn_hidden
      - baselines.dqn_n_sampled_goal
    outs:
      - ../reports/experiments/baselines/cells/${item.run}-${item.seed}.csv:
          cache: false
      - ../reports/experiments/baselines/cells/${item.run}-${item.seed}_timings.csv:
          cache: false
  baselines:
    cmd: >-
      python ../stages/report.py baselines
      --params params.yaml
      --root ../reports/experiments
    params:
      - baselines.runs
      - baselines.seeds
    deps:
      - ../stages/_common.py
      - ../stages/_experiments.py
      - ../stages/report.py
      - src/uvfa/__init__.py
      - src/uvfa/core
      - src/uvfa/data
      - src/uvfa/envs
      - src/uvfa/experiments
      - src/uvfa/learn
      - src/uvfa/models
      - src/uvfa/pipeline
      - src/uvfa/plots
      - ../reports/experiments/baselines/cells
    outs:
      - ../reports/experiments/baselines/results.csv:
          cache: false
      - ../reports/experiments/baselines/baselines.png:
          cache: false
      - ../reports/experiments/baselines/table.csv:
          cache: false
      - ../reports/experiments/baselines/table.md:
          cache: false
