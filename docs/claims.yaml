# The paper's claims (Schaul et al., ICML 2015: main text, supplement, section 5.2 and supplement C for Ms Pacman),
# one entry each; scripts/results_page.py renders docs/results.md from this file and the committed results
# (reports/). `paper` is the number the paper gives (null where it shows only a curve or says something
# qualitative); `ours` names the committed file, column or key and the rows kept (one per seed).
claims:
  # Fig. 2: embeddings of one-room LavaWorld
  - id: fig2_embeddings
    where: Fig. 2
    claim: >-
      The low-rank state and goal embeddings of a one-room LavaWorld, mapped to 2-D by t-SNE, both recover the cycle
      and dead-end structure of the original environment.
    paper: null
    ours:
      file: reports/experiments/fig5_rank/results.csv
      column: policy_quality
      filter: {env: one_room_7x7, form: V, method: svd_full, rank: 7}
      beside:
        - {label: goal-blind floor, column: floor_goal_blind_all}
        - {label: random floor, column: floor_random_all}
    comparable: false
    figure: reports/experiments/fig2_embeddings/fig2_embeddings.png
    command: make fig5_rank fig2_embeddings
    note: >-
      The figure is a picture with no number; ours is the policy quality of the rank-7 SVD of the same world's V*
      whose embeddings the t-SNE maps show (the figure keeps lava cells as goals, fig5_rank does not).

  # Fig. 3: two-stage against end-to-end training, 2-room 7x7 LavaWorld
  - id: fig3_two_stage
    where: Fig. 3, Sec. 3.1
    claim: >-
      Training can be sped up by an order of magnitude when using the two-stage approach, compared to end-to-end
      training, on a 2-room 7x7 LavaWorld.
    paper: null
    ours:
      file: reports/experiments/fig3_learning_curves/lavaworld/results.csv
      column: policy_quality_train
      filter: {method: two_stage_dot, form: V, step: 100}
      beside:
        - {label: test goals, column: policy_quality_test}
        - {label: goal-blind floor, column: floor_goal_blind_train}
        - {label: random floor, column: floor_random_train}
    comparable: false
    figure: reports/experiments/fig3_learning_curves/lavaworld/fig3_learning_curves.png
    command: make fig3_learning_curves
    note: >-
      Two-stage dot UVFA on the training goals after 100 steps (2,000 samples), to be read against fig3_end_to_end,
      the end-to-end dot UVFA after ten times as many steps.

  - id: fig3_end_to_end
    where: Fig. 3
    claim: >-
      End-to-end supervised regression of the two-stream dot-product and the concatenated architectures learns the
      same UVFA far more slowly than two-stage training.
    paper: null
    ours:
      file: reports/experiments/fig3_learning_curves/lavaworld/results.csv
      column: policy_quality_train
      filter: {method: e2e_dot, form: V, step: 1000}
      beside:
        - {label: concatenated (e2e_concat), column: policy_quality_train, filter: {method: e2e_concat}}
        - {label: two-stage dot at the same step, column: policy_quality_train, filter: {method: two_stage_dot}}
        - {label: goal-blind floor, column: floor_goal_blind_train}
        - {label: random floor, column: floor_random_train}
    comparable: false
    figure: reports/experiments/fig3_learning_curves/lavaworld/fig3_learning_curves.png
    command: make fig3_learning_curves
    note: >-
      End-to-end dot on the training goals after 1,000 steps (2 x 10^4 samples), beside the concatenated network and
      the two-stage dot UVFA at the same step.

  # Fig. 4: rank-3 factors of four-rooms
  - id: fig4_factors
    where: Fig. 4
    claim: >-
      A rank-3 factorization of the four-rooms UVFA reconstructs the values of 5 goals, its first factor appearing
      to encode inside-vs-corners and the other two jointly room identity.
    paper: null
    ours:
      file: reports/experiments/fig5_rank/results.csv
      column: policy_quality
      filter: {env: four_rooms, form: V, method: svd_full, rank: 3}
      beside:
        - {label: goal-blind floor, column: floor_goal_blind_all}
        - {label: random floor, column: floor_random_all}
    comparable: false
    figure: reports/experiments/fig4_factors/fig4_factors.png
    command: make fig5_rank fig4_factors
    note: >-
      The figure is a picture; ours is the policy quality, over all goals, of the rank-3 SVD of four-rooms' V*
      that the figure draws.

  # Fig. 5: tabular completion against rank
  - id: fig5_rank_v
    where: Fig. 5, Sec. 4.2
    claim: >-
      A small rank of n = 7 provides sufficient performance, "i.e., 90% policy quality, see Figure 5", on unseen
      values of the four-rooms table.
    paper: 0.9
    better: higher
    ours:
      file: reports/experiments/fig5_rank/results.csv
      column: policy_quality
      filter: {env: four_rooms, form: V, method: als, rank: 7}
      beside:
        - {label: full-data SVD (svd_full), column: policy_quality, filter: {method: svd_full}}
        - {label: Q form, column: policy_quality, filter: {form: Q}}
        - {label: goal-blind floor, column: floor_goal_blind_all}
        - {label: random floor, column: floor_random_all}
    comparable: true
    figure: reports/experiments/fig5_rank/fig5_rank.png
    command: make fig5_rank
    note: >-
      Completed by ALS from half of the entries (the paper does not give the fraction hidden), beside the rank-7 SVD
      of the full matrix and the Q form.

  - id: fig5_rank_lava
    where: Fig. 5, Sec. 4.2
    claim: >-
      On the 7x7 one-room LavaWorld of section 4.2, "a small rank of n = 7" provides "90% policy quality".
    paper: 0.9
    better: higher
    ours:
      file: reports/experiments/fig5_rank/results.csv
      column: policy_quality
      filter: {env: one_room_7x7, form: V, method: als, rank: 7}
      beside:
        - {label: full-data SVD (svd_full), column: policy_quality, filter: {method: svd_full}}
        - {label: goal-blind floor, column: floor_goal_blind_all}
        - {label: random floor, column: floor_random_all}
    comparable: true
    figure: reports/experiments/fig5_rank/fig5_rank.png
    command: make fig5_rank
    note: >-
      Half of a small matrix hidden (lava cells are not goals), so from rank 7 on the observed entries barely
      determine the factors; the full-data SVD is beside it.

  - id: fig5_saturation
    where: Fig. 5, Sec. 4.1
    claim: >-
      The policy quality saturated at an optimal behavior level already at a low rank.
    paper: null
    ours:
      file: reports/experiments/fig5_rank/results.csv
      column: policy_quality
      filter: {env: four_rooms, form: V, method: als, rank: 10}
      beside:
        - {label: rank 20, column: policy_quality, filter: {rank: 20}}
        - {label: goal-blind floor, column: floor_goal_blind_all}
    comparable: false
    figure: reports/experiments/fig5_rank/fig5_rank.png
    command: make fig5_rank
    note: >-
      Four-rooms, V form, half hidden, rank 10; read the flatness of the curve from rank 20 beside it.

  - id: fig5_mse
    where: Fig. 5, Sec. 4.1
    claim: >-
      While policy quality saturates, the value error (prediction error on unseen values) kept improving with rank.
    paper: null
    better: lower
    ours:
      file: reports/experiments/fig5_rank/results.csv
      column: mse_hidden
      filter: {env: four_rooms, form: V, method: als, rank: 20}
      beside:
        - {label: rank 12, column: mse_hidden, filter: {rank: 12}}
        - {label: full-data SVD at rank 12, column: mse_hidden, filter: {method: svd_full, rank: 12}}
        - {label: full-data SVD at rank 20, column: mse_hidden, filter: {method: svd_full}}
    comparable: false
    figure: reports/experiments/fig5_rank/fig5_rank.png
    command: make fig5_rank
    note: >-
      MSE on the hidden half at rank 20, beside the completion at rank 12 and the full-data SVD (method svd_full) at
      both ranks.

  # Fig. 6: sparsity at rank 7
  - id: fig6_sparsity
    where: Fig. 6, Sec. 4.1
    claim: >-
      Matrix completion at rank n = 7 provides successful generalisation, and policy quality degrades gracefully as
      less and less value information is provided (sparsity up to 0.8).
    paper: null
    ours:
      file: reports/experiments/fig6_sparsity/results.csv
      column: policy_quality
      filter: {env: four_rooms, form: V, method: als, sparsity: 0.8}
      beside:
        - {label: nothing hidden, column: policy_quality, filter: {sparsity: 0.0}}
        - {label: half hidden, column: policy_quality, filter: {sparsity: 0.5}}
        - {label: goal-blind floor, column: floor_goal_blind_all}
        - {label: random floor, column: floor_random_all}
    comparable: false
    figure: reports/experiments/fig6_sparsity/fig6_sparsity.png
    command: make fig6_sparsity
    note: >-
      Four-rooms with 80% of the entries hidden, beside the same column with nothing and half hidden.

  # Fig. 7: interpolation to unseen goals, 1-room 7x7 LavaWorld
  - id: fig7_interpolation
    where: Fig. 7, Sec. 4.2
    claim: >-
      With two-stage training on a random half of the goals and n = 7, it is possible to interpolate the value
      function to a useful level of quality on the test set of goals of a 1-room 7x7 LavaWorld.
    paper: null
    ours:
      file: reports/experiments/fig7_interpolation/lavaworld/results.csv
      column: policy_quality_test
      filter: {arch: partially_symmetric, form: V, samples: 20000}
      beside:
        - {label: goal-blind floor, column: floor_goal_blind_test}
        - {label: random floor, column: floor_random_test}
    comparable: false
    figure: reports/experiments/fig7_interpolation/lavaworld/fig7_interpolation.png
    command: make fig7_interpolation
    note: >-
      Partially symmetric UVFA (first layer shared by phi and psi), pixel states and goals, 2 x 10^4 samples (the
      paper's axis runs to 10^5).

  - id: fig7_separate_mlps
    where: Fig. 7, Sec. 4.2
    claim: >-
      The interpolation to unseen goals holds with "a separate three-layer MLP" for phi and for psi.
    paper: null
    ours:
      file: reports/experiments/fig7_interpolation/lavaworld/results.csv
      column: policy_quality_test
      filter: {arch: two_stream, form: V, samples: 20000}
      beside:
        - {label: partially symmetric, column: policy_quality_test, filter: {arch: partially_symmetric}}
        - {label: goal-blind floor, column: floor_goal_blind_test}
        - {label: random floor, column: floor_random_test}
    comparable: false
    figure: reports/experiments/fig7_interpolation/lavaworld/fig7_interpolation.png
    command: make fig7_interpolation
    note: >-
      The paper's literal separate MLPs on pixel goals, to be read against the goal-blind floor: a pixel goal they
      never saw is in effect an unseen one-hot.

  # Fig. 8: extrapolation to the fourth room
  - id: fig8_extrapolation
    where: Fig. 8, Sec. 4.3
    claim: >-
      A partially symmetric UVFA trained only on goals in the first 3 rooms of four-rooms extrapolates to goals in
      the fourth room, "with a policy quality of 24% +- 8%".
    paper: 0.24
    better: higher
    ours:
      file: reports/experiments/fig8_extrapolation/results.csv
      column: policy_quality_test
      filter: {features: observation, fine_tune: 0}
      beside:
        - {label: one-hot features, column: policy_quality_test, filter: {features: onehot}}
        - {label: goal-blind floor, column: floor_goal_blind_test}
        - {label: random floor, column: floor_random_test}
    comparable: true
    figure: reports/experiments/fig8_extrapolation/fig8_extrapolation.png
    command: make fig8_extrapolation
    note: >-
      Pixel features for states and goals, V form, no fine-tuning, beside one-hot features.

  # Fig. 9: Algorithm 1 with a Horde of 12 demons, 3-room 7x7 LavaWorld
  - id: fig9_train
    where: Fig. 9, Sec. 5.1
    claim: >-
      A UVFA with n = 6 learned from a Horde of 12 demons on a 3-room 7x7 LavaWorld has an adequate prediction
      error on the training goals ("MSE of 0.6").
    paper: 0.6
    better: lower
    ours:
      file: reports/experiments/fig9_horde/results.csv
      column: nmse_train
      filter: {b1: 10000, b3: 10000}
      beside:
        - {label: absolute MSE, column: mse_train}
    comparable: false
    figure: reports/experiments/fig9_horde/fig9_horde.png
    command: make fig9_horde
    note: >-
      The paper's MSE cannot be an absolute MSE of values in [0, 1]; ours is MSE / Var(Q*) at b1 = b3 = 10^4,
      beside the absolute MSE.

  - id: fig9_test
    where: Fig. 9, Sec. 5.1
    claim: >-
      The same UVFA generalises to a test set of 25 unseen goals, with a prediction error "generally better on the
      test set (MSE of 0.4)", though with an overfitting trend toward the larger number of updates.
    paper: 0.4
    better: lower
    ours:
      file: reports/experiments/fig9_horde/results.csv
      column: nmse_test
      filter: {b1: 10000, b3: 10000}
      beside:
        - {label: training goals, column: nmse_train}
        - {label: at b3 = 3200, column: nmse_test, filter: {b3: 3200}}
        - {label: absolute MSE, column: mse_test}
    comparable: false
    figure: reports/experiments/fig9_horde/fig9_horde.png
    command: make fig9_horde
    note: >-
      MSE / Var(Q*) on the 25 test goals, beside the training goals, the same at fewer updates, and the absolute MSE.

  - id: fig9_experience
    where: Fig. 9, Sec. 5.1
    claim: >-
      There is a tipping point in the quantity of experience (b1) after which the UVFA approximates the ground
      truth reasonably well, while training iterations (b3) lead to smooth improvement.
    paper: null
    better: lower
    ours:
      file: reports/experiments/fig9_horde/results.csv
      column: nmse_test
      filter: {b1: 1000, b3: 10000}
      beside:
        - {label: demon coverage, column: coverage}
        - {label: at b1 = 3000, column: nmse_test, filter: {b1: 3000}}
        - {label: at b1 = 10^4, column: nmse_test, filter: {b1: 10000}}
        - {label: at b1 = 10^5, column: nmse_test, filter: {b1: 100000}}
    comparable: false
    figure: reports/experiments/fig9_horde/fig9_horde.png
    command: make fig9_horde
    note: >-
      Below the tipping point, 10^3 transitions leave demons uncovered, beside the same measure at more experience
      (read with fig9_test).

  # Section 5.1 on four-rooms: the root pipeline
  - id: sec51_horde_four_rooms
    where: Sec. 5.1 (Algorithm 1)
    claim: >-
      A UVFA built by Algorithm 1 from a Horde's values generalizes to those goals for which no demon was trained.
    paper: null
    ours:
      file: reports/metrics.json
      key: test.policy_quality
    comparable: false
    figure: reports/figures/value_maps.png
    command: make repro
    note: >-
      Four-rooms, half of the goals as demons and the other half as test goals, rank 7; the goal-blind floor on the
      test goals is test.goal_blind of reports/floors.json.

  # Section 5.2 and Fig. 10: Ms Pacman
  - id: fig10_pacman_value_maps
    where: Fig. 10, Sec. 5.2
    claim: >-
      A UVFA trained only from 29 training-pellet demons approximates, on 5 unseen pellet goals, the value functions
      learned directly by a larger Horde: "a UVFA learned from a small Horde can successfully approximate the
      knowledge of a much larger Horde".
    paper: null
    ours:
      file: reports/pacman/metrics.json
      key: test_map_corr
    comparable: false
    figure: reports/pacman/figures/value_maps.png
    command: make pacman
    note: >-
      Correlation of the UVFA's value map with the test pellet's own demon's over the legal cells, with tabular
      demons over Pacman's cell (the CPU preset); the nearest training pellet's demon is test_nearest_train_map_corr.

  - id: sec52_pacman_policy
    where: Sec. 5.2
    claim: >-
      Preliminary, non-quantitative experiments indicate that the resulting policy quality of the Ms Pacman UVFA on
      unseen pellets is decent.
    paper: null
    ours:
      file: reports/pacman/metrics.json
      key: reach_rate.uvfa
    comparable: false
    figure: reports/pacman/figures/reach_rates.png
    command: make pacman
    note: >-
      Reach rate, not policy quality: the share of 100 starts per test pellet that eat it within 200 steps, ghosts
      active; the random floor and the pellet's own demon are reach_rate.random and reach_rate.demon.

  # Fig. 11: direct bootstrapping against the fraction of pairs held out
  - id: fig11_all_pairs
    where: Fig. 11, Sec. 5.3
    claim: >-
      With direct bootstrapping (Equation 1) and h = gamma^||a - b||, on a 2-room 10x10 LavaWorld after 10^4
      updates, "we do not recover 100% policy quality with this setup".
    paper: null
    ours:
      file: reports/experiments/fig11_bootstrap/results.csv
      column: policy_quality
      filter: {model: da_shared, held_out_fraction: 0.0}
      beside:
        - {label: literal Q UVFA, column: policy_quality, filter: {model: literal}}
    comparable: false
    figure: reports/experiments/fig11_bootstrap/fig11_bootstrap.png
    command: make fig11_bootstrap
    note: >-
      Nothing held out; supplement D's shared D_A acting through the model (V-only bootstrapping), 10^4 updates of
      24 transitions x 64 goals.

  - id: fig11_quarter_trained
    where: Fig. 11, Sec. 5.3
    claim: >-
      The directly bootstrapped UVFA generalises well to held-out (s, g) pairs "as long as it is trained on about a
      quarter of the possible (s, g) pairs".
    paper: null
    ours:
      file: reports/experiments/fig11_bootstrap/results.csv
      column: policy_quality_held_out
      filter: {model: da_shared, held_out_fraction: 0.75}
      beside:
        - {label: trained pairs, column: policy_quality_trained}
        - {label: held-out pairs at 90% held out, column: policy_quality_held_out, filter: {held_out_fraction: 0.9}}
    comparable: false
    figure: reports/experiments/fig11_bootstrap/fig11_bootstrap.png
    command: make fig11_bootstrap
    note: >-
      Policy quality on the 75% of pairs never trained, beside the trained pairs and the held-out ones at 90% held
      out.

  - id: fig11_literal
    where: Fig. 11, Sec. 5.3
    claim: >-
      The same holds for the UVFA Q(s, a, g) trained literally by Equation 1 with a distance-based h.
    paper: null
    ours:
      file: reports/experiments/fig11_bootstrap/results.csv
      column: policy_quality_held_out
      filter: {model: literal, held_out_fraction: 0.75}
      beside:
        - {label: nothing held out, column: policy_quality, filter: {held_out_fraction: 0.0}}
        - {label: shared D_A, column: policy_quality_held_out, filter: {model: da_shared}}
    comparable: false
    figure: reports/experiments/fig11_bootstrap/fig11_bootstrap.png
    command: make fig11_bootstrap
    note: >-
      The paper's literal Q UVFA (our ablation), which stays on a plateau near the uniform policy at this budget;
      read with fig11_quarter_trained.

  # Section 5.3 on four-rooms: the root pipeline's bootstrap stage
  - id: sec53_bootstrap_four_rooms
    where: Sec. 5.3 (Equation 1)
    claim: >-
      Instead of a detour via an explicit Horde, a UVFA can be trained end-to-end with direct bootstrapping updates
      (a variant of Q-learning, Equation 1) with a distance-based h, and generalises to (s, g) pairs it was not
      trained on.
    paper: null
    ours:
      file: reports/bootstrap.json
      key: policy_quality_held_out
    comparable: false
    figure: null
    command: make repro
    note: >-
      Four-rooms, one-hot states and goals, rank 15, 10^4 updates, 25% of the pairs held out; the trained pairs'
      score is policy_quality_trained of the same file.

  # Fig. 12: transfer to unseen goals, 3-room 7x7 LavaWorld
  - id: fig12_transfer
    where: Fig. 12, Sec. 4.2, Sec. 7
    claim: >-
      Embeddings learned on the training set of goals permit the system to attain good performance on the test set
      "with just 1000 samples, rather than 100000 samples when training from scratch" (3-room 7x7 LavaWorld,
      n = 15).
    paper: null
    ours:
      file: reports/experiments/fig12_transfer/results.csv
      column: policy_quality_test
      filter: {method: transfer, samples: 1000}
      beside:
        - {label: before any test-goal sample, column: policy_quality_test, filter: {samples: 0}}
        - {label: test MSE, column: mse_test}
        - {label: goal-blind floor, column: floor_goal_blind_test}
        - {label: random floor, column: floor_random_test}
    comparable: false
    figure: reports/experiments/fig12_transfer/fig12_transfer.png
    command: make fig12_transfer
    note: >-
      Supervised (section 4.2's protocol), pre-trained two-stage on half of the goals and continued at lr 0.0005.

  - id: fig12_scratch
    where: Fig. 12
    claim: >-
      The baseline, training on the test set of goals from scratch (end-to-end), needs about 100000 samples to
      attain good performance.
    paper: null
    ours:
      file: reports/experiments/fig12_transfer/results.csv
      column: policy_quality_test
      filter: {method: scratch, samples: 100000}
      beside:
        - {label: test MSE, column: mse_test}
        - {label: transfer's test MSE at 10^3 samples, column: mse_test, filter: {method: transfer, samples: 1000}}
        - {label: goal-blind floor, column: floor_goal_blind_test}
        - {label: random floor, column: floor_random_test}
    comparable: false
    figure: reports/experiments/fig12_transfer/fig12_transfer.png
    command: make fig12_transfer
    note: >-
      Same architecture from the seed's initial weights at lr 0.005; compare its test MSE with transfer's at 10^3
      samples.

  # Fig. 13: completion illustration
  - id: fig13_completion
    where: Fig. 13 (appendix), Sec. 4.1
    claim: >-
      Sparse matrix completion at rank 7 (OptSpace) reconstructs the value table of a 2-room 7x7 LavaWorld from an
      observed half of its entries.
    paper: null
    ours:
      file: reports/experiments/fig13_completion/summary.json
      key: policy_quality
    comparable: false
    figure: reports/experiments/fig13_completion/fig13_completion.png
    command: make fig13_completion
    note: >-
      One completion (seed 0), V form, ALS in place of OptSpace; the goal-blind floor is floor_goal_blind_all of the
      same file.

  # Supplement D: reachability embeddings, h = gamma^D
  - id: figd_lava_ds
    where: Suppl. D
    claim: >-
      On a 2-room 10x10 LavaWorld, the symmetric distance D_S = ||phi(s) - psi(g)||_2 with shared embeddings reaches
      policy quality 0.95.
    paper: 0.95
    better: higher
    ours:
      file: reports/experiments/figD_embeddings/results.csv
      column: policy_quality
      filter: {run: lava_2x10-ds_shared, step: 10000}
      beside:
        - {label: doors that lead both ways alike, column: policy_quality, filter: {run: lava_2x10_portal-ds_shared}}
    comparable: true
    figure: reports/experiments/figD_embeddings/figD_embeddings.png
    command: make figD_embeddings
    note: >-
      Our reconstruction of the world (the paper gives no layout), 10^4 updates of 8 transitions x 64 goals.

  - id: figd_lava_da
    where: Suppl. D
    claim: >-
      On the same 2-room 10x10 LavaWorld, the asymmetric D_A = ||sigmoid(psi_1(g)) * (phi(s) - psi_2(g))||_2 reaches
      policy quality 1.0.
    paper: 1.0
    better: higher
    ours:
      file: reports/experiments/figD_embeddings/results.csv
      column: policy_quality
      filter: {run: lava_2x10-da_shared, step: 10000}
      beside:
        - {label: unshared D_A, column: policy_quality, filter: {run: lava_2x10-da_unshared}}
        - {label: Q, column: policy_quality, filter: {run: lava_2x10-q}}
    comparable: true
    figure: reports/experiments/figD_embeddings/figD_embeddings.png
    command: make figD_embeddings
    note: >-
      Same world and budget as figd_lava_ds, phi = psi_2.

  - id: figd_four_rooms_sharing
    where: Suppl. D
    claim: >-
      On an 8x8 four-rooms, sharing the embeddings between states and goals learns best.
    paper: null
    ours:
      file: reports/experiments/figD_embeddings/results.csv
      column: policy_quality
      filter: {run: four_rooms_8x8-ds_shared, step: 1000}
      beside:
        - {label: unshared D_S, column: policy_quality, filter: {run: four_rooms_8x8-ds_unshared}}
        - {label: shared D_S after 10^4, column: policy_quality, filter: {step: 10000}}
        - {label: unshared D_S after 10^4, column: policy_quality, filter: {run: four_rooms_8x8-ds_unshared, step: 10000}}
    comparable: false
    figure: reports/experiments/figD_embeddings/figD_embeddings.png
    command: make figD_embeddings
    note: >-
      D_S with phi = psi after 1,000 updates, beside the unshared D_S then and both at the end.

  - id: figd_four_rooms_q
    where: Suppl. D
    claim: >-
      On the 8x8 four-rooms, Q learns about 4x slower than V.
    paper: null
    ours:
      file: reports/experiments/figD_embeddings/results.csv
      column: policy_quality
      filter: {run: four_rooms_8x8-q, step: 4000}
      beside:
        - {label: Q after 1000, column: policy_quality, filter: {step: 1000}}
        - {label: shared D_S after 1000, column: policy_quality, filter: {run: four_rooms_8x8-ds_shared, step: 1000}}
    comparable: false
    figure: reports/experiments/figD_embeddings/figD_embeddings.png
    command: make figD_embeddings
    note: >-
      Q (Equation 1) after 4,000 updates, to be read against the shared V models after 1,000
      (figd_four_rooms_sharing).

silent:
  - what: the discount of the gridworlds and LavaWorlds
    choice: gamma 0.9 (the paper states 0.95 only for Ms Pacman)
    param: env.gamma
  - what: the fraction of the table hidden in Fig. 5's rank sweep
    choice: half of the entries (sparsity 0.5), drawn per seed
    param: "experiments/params.yaml: fig5_rank.sparsity"
  - what: the completion solver's regularisation and iterations
    choice: masked ALS with ridge 0.05 and 50 sweeps, in place of OptSpace, whose reference gradient stalls on these
      ill-conditioned tables
    param: "experiments/params.yaml: fig5_rank.ridge"
  - what: how a V(s, g) table or UVFA induces a policy
    choice: the one-step lookahead through the world's deterministic model (V form, the default), with the Q form
      ((s, a) x g) beside it
    param: "experiments/params.yaml: fig5_rank.forms"
  - what: whether lava cells are goals
    choice: no; lava cells stay states but are neither training nor test goals
    param: "experiments/params.yaml: lava_fig7_interpolation.lava_goals"
  - what: Fig. 7's training samples and how far its axis runs
    choice: regression samples (steps x minibatch 20), up to 2 x 10^4 (the paper's axis runs to 10^5)
    param: "experiments/params.yaml: lava_fig7_interpolation.samples"
  - what: the inputs of phi and psi in the four-rooms root pipeline
    choice: one-hot states, (row, col) coordinates of the goal
    param: regress.goal_features
  - what: Algorithm 1's Horde budget b2 and the demons' step size on four-rooms
    choice: 10^6 tabular Q-learning updates at step size 0.5 over 2 x 10^4 logged transitions
    param: horde.updates
  - what: Fig. 9's Horde budget b2 and the number of seeds
    choice: 10^6 demon updates, 3 seeds, b1 and b3 swept over 10^3-10^5 and 10^2-10^4
    param: "experiments/params.yaml: fig9_horde.b2"
  - what: which UVFA Fig. 11 bootstraps and its minibatch
    choice: supplement D's shared D_A acting through the model, beside the literal Q UVFA of Equation 1; 24
      transitions x 64 goals per update
    param: "experiments/params.yaml: fig11_bootstrap.models"
  - what: the learning rate of Fig. 12's transfer phase
    choice: 0.0005 from the pre-trained weights (0.005 undoes the pre-training), 0.005 for scratch
    param: "experiments/params.yaml: fig12_transfer.transfer_lr"
  - what: supplement D's input scaling
    choice: inputs standardised per feature over the states
    param: "experiments/params.yaml: figD_embeddings.inputs"
  - what: supplement D's bootstrap targets
    choice: from a copy of the model refreshed every 100 updates
    param: "experiments/params.yaml: figD_embeddings.target_update_every"
  - what: Ms Pacman's behaviour policy and episode length
    choice: uniform random over the 4 moves, restarting at a random legal cell every 10 steps or at a lost life
    param: "pacman/params.yaml: generate.episode_length"
  - what: how the Ms Pacman UVFA's policy is scored
    choice: reach rate within 200 steps of its soft-max policy (tau 0.01) from 100 seeded starts per test pellet,
      ghosts active and frozen
    param: "pacman/params.yaml: evaluate.max_steps"
beyond:
  - title: the field's baselines (HER, goal-conditioned DQN) beside the UVFA
    what: >-
      Not a claim of the paper: Algorithm 1 (uvfa_horde) and direct bootstrapping (uvfa_bootstrap) on a random-walk
      log, beside Stable-Baselines3's DQN with hindsight relabelling (her_dqn: relabelled transitions terminal where
      the pseudo-discount is 0; her_dqn_stock: SB3's buffer as shipped) and without it (dqn_goal), on four-rooms, the
      2-room 10x10 LavaWorld and MiniGrid-FourRooms, scored by exact soft-max and greedy policy quality. A DQN's
      commanded goals are training goals; relabelled goals may be held-out goals. Where q_max differs from Q*'s,
      read the greedy columns. The protocol: experiments/README.md.
    table: reports/experiments/baselines/table.md
    figure: reports/experiments/baselines/baselines.png
    command: make baselines
    means:
      file: reports/experiments/baselines/results.csv
      by: [env]
      caption: >-
        The floors and the ceiling of each world, the same for every method (mean over seeds and budgets): the
        uniform random policy, a goal-blind Q (the training goals' mean Q* for every goal) under the soft-max and the
        greedy policy, and the greedy policy of Q* itself (above 1: the soft-max of Q* at tau 0.05 is not greedy).
      columns: [floor_random_held_out, floor_goal_blind_train, floor_goal_blind_held_out,
                greedy_floor_goal_blind_train, greedy_floor_goal_blind_held_out, greedy_star_train,
                greedy_star_held_out]
