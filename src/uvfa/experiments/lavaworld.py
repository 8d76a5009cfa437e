"""The paper's LavaWorld experiments (sections 3-5; Figs. 2, 3, 7, 9, 12 and 13), one function per cell.

Each function builds its own :class:`uvfa.envs.world.World` from a built-in layout name (:func:`lava_world`),
its own ground truth Q* (:func:`uvfa.core.truth.value_iteration`, every state a goal) and, where the experiment
needs one, its own seeded history. Rows are plain dicts of the params that made them and the measured
numbers, with no timings, so equal configs give equal rows; wall-clock timings come back separately.

What the learner sees (section 4.2): phi takes the state's pixel observation, the current room only,
(H, W, 4) one-hot over (agent, lava, empty, door), flattened to H * W * 4 (``World.features("observation")``); psi
takes the goal's pixel observation, the goal drawn as a desired state grid, which is the observation of
the goal state. The room index is never an input: states of rooms that look alike get equal inputs.
Q forms: phi(s) has one head of n outputs per action (uvfa.models.architectures, Figs. 3 and 7), or, for the
Horde experiment (Algorithm 1, line 21, phi(s_t, a_t)), phi's input is the observation joined with a
one-hot of the action (uvfa.models.networks.state_action_features).

Sections (the params.yaml names; errors name ``<section>.<key>``): ``fig2_embeddings``,
``lava_fig3_learning_curves``, ``lava_fig7_interpolation``, ``fig9_horde``, ``fig12_transfer``, ``fig13_completion``
(:data:`LAVA_EXPERIMENTS`). The four-rooms Figs. 3 and 7 keep ``fig3_learning_curves`` and
``fig7_interpolation`` (uvfa.experiments.four_rooms).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from uvfa.core.errors import ConfigError
from uvfa.core.mdp import TabularMDP
from uvfa.core.metrics import FORMS, split_floors, split_scores, values_of_form
from uvfa.core.policy import policy_quality
from uvfa.core.validate import (
    Config,
    check_at_least,
    check_choice,
    check_each,
    check_flag,
    check_fraction,
    check_half_open_unit,
    check_int_list,
    check_nonempty,
    check_open_unit,
    check_positive,
    check_positive_int,
    check_seed,
    param,
)
from uvfa.envs.world import FEATURE_KINDS, STATE_GOAL_NAMES, World, make_world
from uvfa.experiments.completion import (
    COMPLETION_METHODS,
    complete_factors,
    completion_matrix,
    completion_scores,
    draw_mask,
)
from uvfa.experiments.four_rooms import (
    FIG3_METHODS,
    PointEvaluator,
    WorldConfig,
    check_fig3_method,
    check_named_env,
    check_state_goal_env,
    experiment_world,
    goal_candidates,
    q_table,
    row_params,
    split_candidates,
)

METRIC_NAMES = ("mse_train", "mse_test", "nmse_train", "nmse_test", "policy_quality_train", "policy_quality_test")


# ------------------------------------------------------------------------------------------
# The world the learner sees
# ------------------------------------------------------------------------------------------


def lava_world(name: str, gamma: float, param: str = "env") -> World:
    """The World a name alone builds whose goals are states (:func:`check_named_env`); ``param`` names it in
    errors."""
    check_named_env(param, name)
    return make_world(name, None, gamma)


def _check_rank(param: str, rank: int, rows: int, cols: int) -> None:
    if rank > min(rows, cols):
        raise ConfigError(f"{param}: rank {rank} exceeds the {rows} x {cols} data matrix; lower it")


# ------------------------------------------------------------------------------------------
# Figs. 3 and 7: the world, the goals and the two forms of the UVFA (sections 3, 4)
# ------------------------------------------------------------------------------------------

#: Fig. 7's architectures, the two-stream kinds that two-stage training fits with separate phi and psi targets
FIG7_ARCHS = ("two_stream", "partially_symmetric")


def goal_split(
    section: str, world: World, fraction: float, lava_goals: bool, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Training goals a random ``fraction`` of the goal candidates (uvfa.experiments.four_rooms.goal_candidates,
    split as the four-rooms cells are), the rest test goals (section 4.2). Returns (train, test), sorted states."""
    return split_candidates(goal_candidates(world, lava_goals), fraction, seed, f"{section}.train_goal_fraction")


def _check_forms(param: str, values) -> None:
    check_nonempty(param, values, "form", check_choice, FORMS)


# ------------------------------------------------------------------------------------------
# Fig. 3: learning curves on the 2-room 7x7 LavaWorld (section 3.1)
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LavaFig3Config(WorldConfig):
    """``lava_fig3_learning_curves``: e2e concat, e2e two-stream dot and two-stage dot (Fig. 3, section 3.1).

    The data are the ground truth of every state (V*, or Q* of every (s, a)) for the training goals; curves on
    training and test goals, for each form.
    """

    section: ClassVar[str] = "lava_fig3_learning_curves"

    env: str = param("two_rooms_7x7", check_state_goal_env)
    """the world: a built-in LavaWorld layout (the paper: ``two_rooms_7x7``), ``lava_file`` (a LavaWorld layout file,
    ``layout_file``), or a gridworld (``four_rooms``, ``file``)."""
    layout_file: str = "../layouts/example.txt"
    """the layout file when env is ``lava_file`` or ``file``: a path relative to experiments/ (where the cells run).
    Its stage depends on this file whatever the world (dvc.yaml names it), so it must exist."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1)."""
    methods: tuple = param(FIG3_METHODS, check_each, check_fig3_method)
    """the sweep: ``e2e_concat``, ``e2e_dot``, ``two_stage_dot``; one DVC cell each."""
    forms: tuple = param(FORMS, _check_forms)
    """UVFA forms trained in every cell (a ``form`` column): ``V`` = V(s, g), acted on through the world's
    deterministic model (one-step lookahead, uvfa.core.metrics.q_of_form), ``Q`` = Q(s, a, g) (phi has A heads)."""
    features: str = param("observation", check_choice, FEATURE_KINDS)
    """the input of phi and psi, the same for states and goals: ``observation`` (pixels, section 4.2: the paper's),
    ``onehot`` or ``coords``."""
    lava_goals: bool = param(False, check_flag)
    """whether lava states count as goals (the paper does not say); false: lava cells are neither training nor test
    goals (they stay states, rows of the data)."""
    train_goal_fraction: float = param(0.5, check_open_unit)
    """fraction of the goal states drawn (per seed) as training goals, in (0, 1); the rest are test goals."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n of the two-stream models."""
    seeds: int = param(10, check_positive_int)
    """seeds 0..seeds-1 in every cell (the paper: 10, min and max shown)."""
    steps: int = param(1000, check_positive_int)
    """training updates (minibatches) of every run (10 seeds x 2 forms per method cell: 1000 keeps the whole figure
    within ~8 minutes of one core; two-stage training has levelled off by then, end-to-end has not)."""
    eval_every: int = param(100, check_positive_int)
    """updates per curve point."""
    lr: float = param(0.005, check_positive)
    """Adam learning rate (supplement B)."""
    batch_size: int = param(20, check_positive_int)
    """minibatch size (supplement B)."""
    hidden: int = param(128, check_positive_int)
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""


def lava_fig3_cell(cfg: LavaFig3Config, method: str) -> tuple[list[dict], list[dict]]:
    """Learning curves of one method for every seed and form (Fig. 3; section 3.1's V(s, g) and Q(s, a, g)).

    Returns metric rows (deterministic; one per seed, form and curve point: step, samples, loss, MSE and mean
    policy quality on training and test goals (uvfa.core.metrics.split_scores), and the floors of those splits,
    uvfa.core.metrics.split_floors) and timing rows (method, form, seed, step, seconds of training up to the
    point, evaluation excluded; for two_stage_dot the SVD of stage 1 is timed apart in ``factorise_seconds``,
    as the paper omits it from its plots).
    """
    import torch

    from uvfa.learn.training import data_from_table, factor_targets, train_e2e, train_two_stage
    from uvfa.models.architectures import build_uvfa

    section = "lava_fig3_learning_curves"
    check_fig3_method(f"{section}.methods", method)
    torch.set_num_threads(1)
    world = experiment_world(section, cfg.env, cfg.layout_file, cfg.gamma)
    mdp, q_star, x = world.mdp, world.q_star, world.features(cfg.features)
    rows, timings = [], []
    for seed in range(cfg.seeds):
        train, test = goal_split(section, world, cfg.train_goal_fraction, cfg.lava_goals, seed)
        splits = {"train": train, "test": test}
        for form in cfg.forms:
            floors = split_floors(q_star, mdp, splits, train, form, cfg.tau)

            def eval_fn(model, form=form):
                return split_scores(q_table(model, x, x), form, q_star, mdp, splits, cfg.tau, acted_mse=True)

            common = dict(lr=cfg.lr, batch_size=cfg.batch_size, eval_fn=eval_fn, eval_every=cfg.eval_every)
            factor_seconds = 0.0
            generator = torch.Generator().manual_seed(seed)
            if method == "two_stage_dot":
                start = time.perf_counter()
                matrix = completion_matrix(q_star, train, form)
                _check_rank(f"{section}.rank", cfg.rank, *matrix.shape)
                targets = factor_targets(matrix, cfg.rank, n_actions=None if form == "V" else mdp.n_actions)
                factor_seconds = time.perf_counter() - start
                model = build_uvfa(
                    "two_stream",
                    form,
                    "dot",
                    x.shape[1],
                    x.shape[1],
                    mdp.n_actions,
                    cfg.rank,
                    cfg.hidden,
                    generator=generator,
                )
                curve = train_two_stage(
                    model, x, targets.phi, x[train], targets.psi, cfg.steps, generator=generator, **common
                )
            else:
                arch = "concat" if method == "e2e_concat" else "two_stream"
                model = build_uvfa(
                    arch,
                    form,
                    None if arch == "concat" else "dot",
                    x.shape[1],
                    x.shape[1],
                    mdp.n_actions,
                    cfg.rank,
                    cfg.hidden,
                    generator=generator,
                )
                data = data_from_table(values_of_form(q_star, form)[train], x, x[train])
                curve = train_e2e(model, data, cfg.steps, generator=generator, **common)
            names = [n for n in curve.metrics if n not in ("phi_loss", "psi_loss")]
            for i, step in enumerate(curve.step):
                rows.append(
                    {
                        "experiment": section,
                        **row_params(cfg),
                        "method": method,
                        "form": form,
                        "seed": seed,
                        "step": int(step),
                        "samples": int(step) * cfg.batch_size,
                        "loss": float(curve.loss[i]),
                        **{n: float(curve.metrics[n][i]) for n in names},
                        "n_train_goals": len(train),
                        "n_test_goals": len(test),
                        **floors,
                    }
                )
                timings.append(
                    {
                        "method": method,
                        "form": form,
                        "seed": seed,
                        "step": int(step),
                        "seconds": float(curve.seconds[i]),
                        "factorise_seconds": factor_seconds,
                    }
                )
    return rows, timings


# ------------------------------------------------------------------------------------------
# Fig. 7: interpolation to unseen goals on the 1-room 7x7 LavaWorld (section 4.2)
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LavaFig7Config(WorldConfig):
    """``lava_fig7_interpolation``: two-stream UVFAs, two-stage training, pixel goals (Fig. 7, section 4.2).

    Every cell trains each form (``forms``) with each architecture (``archs``): the paper's separate MLPs for phi
    and psi, and section 3's partially symmetric one (phi and psi share their first layer), which section 4.3 names
    as what carries what phi learns of states over to psi's unseen goals.
    """

    section: ClassVar[str] = "lava_fig7_interpolation"

    env: str = param("one_room_7x7", check_state_goal_env)
    """the world: a built-in LavaWorld layout (the paper: ``one_room_7x7``), ``lava_file`` (a LavaWorld layout file,
    ``layout_file``), or a gridworld (``four_rooms``, ``file``)."""
    layout_file: str = "../layouts/example.txt"
    """the layout file when env is ``lava_file`` or ``file``: a path relative to experiments/ (where the cells run).
    Its stage depends on this file whatever the world (dvc.yaml names it), so it must exist."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1)."""
    samples: tuple = param((100, 300, 1000, 3000, 10000, 20000), check_int_list)
    """the sweep: regression samples seen (steps = ceil(samples / batch_size)); one DVC cell each (the paper's axis
    runs to 1e5; 2e4 keeps the whole figure, 4 models x 10 seeds per cell, within ~8 minutes of one core)."""
    archs: tuple = param(FIG7_ARCHS, check_nonempty, "architecture", check_choice, FIG7_ARCHS)
    """architectures trained in every cell (an ``arch`` column): ``two_stream`` (separate three-layer MLPs, the
    paper's Fig. 7), ``partially_symmetric`` (phi and psi share their first layer, section 3)."""
    forms: tuple = param(FORMS, _check_forms)
    """UVFA forms trained in every cell (a ``form`` column): ``V`` = V(s, g), stage 1 the S x G matrix of V*
    (section 4.1), acted on through the world's deterministic model (one-step lookahead,
    uvfa.core.metrics.q_of_form); ``Q`` = Q(s, a, g), stage 1 the (S * A) x G matrix of Q*, phi has A heads."""
    features: str = param("observation", check_choice, FEATURE_KINDS)
    """the input of phi and psi, the same for states and goals (partially_symmetric needs that): ``observation``
    (pixels; goals drawn as the desired state's grid, section 4.2: the paper's), ``onehot`` or ``coords``."""
    lava_goals: bool = param(False, check_flag)
    """whether lava states count as goals (the paper does not say); false: lava cells are neither training nor test
    goals (they stay states, rows of the data matrix)."""
    train_goal_fraction: float = param(0.5, check_open_unit)
    """fraction of the goal states drawn (per seed) as training goals, in (0, 1); the rest are test goals."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n, the embedding dimension (the paper: 7)."""
    seeds: int = param(10, check_positive_int)
    """seeds 0..seeds-1 in every cell."""
    fine_tune_steps: int = param(0, check_at_least, 0)
    """updates of section 3.1's optional third stage, end-to-end fine-tuning on the training goals' values after
    stage 2 (0 = none, the paper's Fig. 7)."""
    lr: float = param(0.005, check_positive)
    """Adam learning rate (supplement B)."""
    batch_size: int = param(20, check_positive_int)
    """minibatch size (supplement B)."""
    hidden: int = param(128, check_positive_int)
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""


def fig7_train(
    cfg: LavaFig7Config,
    x: np.ndarray,
    targets,
    train: np.ndarray,
    values,
    form: str,
    arch: str,
    steps: int,
    seed: int,
    n_actions: int,
    eval_fn=None,
    eval_every: int | None = None,
):
    """Stage 2 of two-stage training (section 3.1, Algorithm 1 lines 18-24) of a fresh ``arch`` model of ``form``
    (torch seed ``seed``): phi regressed onto ``targets.phi`` from every state's input ``x``, psi onto
    ``targets.psi`` from the training goals' inputs, ``steps`` updates; then ``cfg.fine_tune_steps`` of end-to-end
    fine-tuning on ``values`` (the form's ground truth, (G, S[, A]) of every goal) of the training goals.
    Returns the model and the stage-2 curve (``eval_fn`` scored every ``eval_every`` updates, default: at the end)."""
    import torch

    from uvfa.learn.training import data_from_table, train_e2e, train_two_stage
    from uvfa.models.architectures import build_uvfa

    generator = torch.Generator().manual_seed(seed)
    model = build_uvfa(arch, form, "dot", x.shape[1], x.shape[1], n_actions, cfg.rank, cfg.hidden, generator=generator)
    curve = train_two_stage(
        model,
        x,
        targets.phi,
        x[train],
        targets.psi,
        steps,
        generator=generator,
        lr=cfg.lr,
        batch_size=cfg.batch_size,
        eval_fn=eval_fn,
        eval_every=eval_every or max(steps, 1),
    )
    if cfg.fine_tune_steps:
        data = data_from_table(values[train], x, x[train])
        train_e2e(
            model,
            data,
            cfg.fine_tune_steps,
            generator=generator,
            lr=cfg.lr,
            batch_size=cfg.batch_size,
            eval_every=cfg.fine_tune_steps,
        )
    return model, curve


def lava_fig7_cell(cfg: LavaFig7Config, samples: int) -> list[dict]:
    """Interpolation (section 4.2). Per seed, training goals a random half of the goal states (:func:`goal_split`);
    per form, stage 1 the rank-n SVD of the data matrix of all states and the training goals (uvfa.experiments.completion.completion_matrix:
    V* as (s, g) for V, Q* as ((s, a), g) for Q); per architecture, stage 2 phi (state input -> n, or A x n for Q)
    and psi (goal input -> n) regressed for ceil(samples / batch_size) steps (:func:`fig7_train`).

    One row per seed, form and architecture: MSE and mean policy quality on training and on test goals
    (uvfa.core.metrics.split_scores), and the floors of both splits (uvfa.core.metrics.split_floors: the uniform policy, a
    goal-blind psi, and for V the lookahead of V_hat = 0).
    """
    import torch

    from uvfa.learn.training import factor_targets

    section = "lava_fig7_interpolation"
    if int(samples) != samples or samples < 1:
        raise ConfigError(f"{section}.samples: must be a list of integers >= 1, got {samples!r}")
    torch.set_num_threads(1)
    world = experiment_world(section, cfg.env, cfg.layout_file, cfg.gamma)
    mdp, q_star, x = world.mdp, world.q_star, world.features(cfg.features)
    steps = -(-int(samples) // cfg.batch_size)
    rows = []
    for seed in range(cfg.seeds):
        train, test = goal_split(section, world, cfg.train_goal_fraction, cfg.lava_goals, seed)
        splits = {"train": train, "test": test}
        for form in cfg.forms:
            matrix = completion_matrix(q_star, train, form)
            _check_rank(f"{section}.rank", cfg.rank, *matrix.shape)
            targets = factor_targets(matrix, cfg.rank, n_actions=None if form == "V" else mdp.n_actions)
            floors = split_floors(q_star, mdp, splits, train, form, cfg.tau)
            values = values_of_form(q_star, form)
            for arch in cfg.archs:
                model, _ = fig7_train(cfg, x, targets, train, values, form, arch, steps, seed, mdp.n_actions)
                rows.append(
                    {
                        "experiment": section,
                        **row_params(cfg),
                        "samples": int(samples),
                        "steps": steps,
                        "seed": seed,
                        "arch": arch,
                        "form": form,
                        **split_scores(q_table(model, x, x), form, q_star, mdp, splits, cfg.tau, acted_mse=True),
                        "n_train_goals": len(train),
                        "n_test_goals": len(test),
                        **floors,
                    }
                )
    return rows


# ------------------------------------------------------------------------------------------
# Fig. 12: transfer to unseen goals from a two-stage UVFA (section 4.2)
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Fig12Config(WorldConfig):
    """``fig12_transfer``: transfer to unseen goals (Fig. 12, cited from section 4.2), supervised.

    Per seed: a UVFA pre-trained two-stage (stage 1 the rank-n SVD of the training goals' matrix, stage 2 phi and
    psi regressed onto its factors, section 3.1) on a random half of the goals; then trained end to end on the
    test goals' ground truth from those weights ('transfer'), against the same architecture from its initial
    weights ('scratch', the caption's "training on the test set from scratch (end-to-end)"). The bootstrapping
    variant of the same protocol is ``fig12_bootstrap`` (uvfa.experiments.bootstrap).
    """

    section: ClassVar[str] = "fig12_transfer"

    seeds: tuple = param((0, 1, 2, 3, 4), check_int_list, 0)
    """the sweep: one DVC cell per seed."""
    env: str = param("three_rooms_7x7", check_state_goal_env)
    """the world: a built-in LavaWorld layout (the paper: ``three_rooms_7x7``), ``lava_file`` (a LavaWorld layout
    file, ``layout_file``), or a gridworld (``four_rooms``, ``file``)."""
    layout_file: str = "../layouts/example.txt"
    """the layout file when env is ``lava_file`` or ``file``: a path relative to experiments/ (where the cells run).
    Its stage depends on this file whatever the world (dvc.yaml names it), so it must exist."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1)."""
    form: str = param("V", check_choice, FORMS)
    """``V`` = V(s, g) (the paper's V(s, g; theta) of section 4), acted on through the world's deterministic model
    (one-step lookahead, uvfa.core.metrics.q_of_form); ``Q`` = Q(s, a, g), phi has A heads."""
    arch: str = param("partially_symmetric", check_choice, FIG7_ARCHS)
    """``partially_symmetric`` (phi and psi share their first layer, section 3: what carries state knowledge over
    to unseen goals, Fig. 7) or ``two_stream`` (separate MLPs)."""
    features: str = param("observation", check_choice, FEATURE_KINDS)
    """the input of phi and psi, the same for states and goals: ``observation`` (pixels, the paper's), ``onehot``
    or ``coords``."""
    lava_goals: bool = param(False, check_flag)
    """whether lava states count as goals (the paper does not say); false: they are neither training nor test
    goals."""
    train_goal_fraction: float = param(0.5, check_open_unit)
    """fraction of the goal states drawn (per seed) as training goals, in (0, 1); the rest are test goals."""
    rank: int = param(15, check_positive_int, what="an integer >= 1")
    """n, the embedding dimension (the paper: 15)."""
    pretrain_steps: int = param(10000, check_positive_int)
    """stage-2 regression updates of the pre-training on the training goals."""
    max_samples: int = param(100000, check_positive_int)
    """test-goal samples (drawn (s, g) entries of the continuation, ``batch_size`` per update) at the last point
    (the paper's axis: 1e5)."""
    points_per_decade: int = param(2, check_positive_int)
    """log-spaced measurement points per decade of samples, from 10 up to max_samples (and 0)."""
    lr: float = param(0.005, check_positive)
    """Adam learning rate of the pre-training and of scratch's training (supplement B)."""
    transfer_lr: float = param(0.0005, check_positive)
    """Adam learning rate of the transfer's continuation from the pre-trained weights (the paper does not say; a
    fine-tuning rate, as Fig. 8's third stage: at ``lr`` the first updates undo much of what pre-training gave the
    test goals)."""
    batch_size: int = param(20, check_positive_int)
    """minibatch size (supplement B)."""
    hidden: int = param(128, check_positive_int)
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""


def fig12_schedule(cfg: Fig12Config) -> np.ndarray:
    """The continuation's measurement points in updates (P,), 0 first: ceil(samples / batch_size) for samples at
    ``points_per_decade`` log-spaced points per decade from 10 to ``max_samples`` (max_samples itself last)."""
    top = math.log10(cfg.max_samples)
    samples = 10 ** (
        np.arange(cfg.points_per_decade, math.floor(top * cfg.points_per_decade) + 1) / cfg.points_per_decade
    )
    steps = np.unique(np.ceil(np.append(samples, cfg.max_samples) / cfg.batch_size).astype(np.int64))
    return np.concatenate([[0], steps[steps >= 1]])


def fig12_cell(cfg: Fig12Config, seed: int) -> tuple[list[dict], dict]:
    """One seed of Fig. 12 (supervised, section 4.2): pre-train two-stage on the training goals, then 'transfer'
    (end-to-end on the test goals' ground truth, from an exact copy of the pre-trained weights) and 'scratch' (the
    same from the seed's initial weights, the same minibatches). Rows: params, seed, method, samples (updates x
    batch_size), steps, uvfa.core.metrics.split_scores on the test and the training goals (mse, mse_q,
    policy_quality) and the floors of both splits (split_floors: uniform, goal-blind psi, V's lookahead of 0).
    Returns the rows (transfer first) and the pre-trained state dict."""
    import copy

    import torch

    from uvfa.learn.training import data_from_table, factor_targets, train_e2e, train_two_stage
    from uvfa.models.architectures import build_uvfa

    section = "fig12_transfer"
    if int(seed) != seed or seed < 0:
        raise ConfigError(f"{section}.seeds: must be a list of integers >= 0, got {seed!r}")
    seed = int(seed)
    torch.set_num_threads(1)
    world = experiment_world(section, cfg.env, cfg.layout_file, cfg.gamma)
    mdp, q_star, x = world.mdp, world.q_star, world.features(cfg.features)
    train, test = goal_split(section, world, cfg.train_goal_fraction, cfg.lava_goals, seed)
    splits = {"test": test, "train": train}
    matrix = completion_matrix(q_star, train, cfg.form)
    _check_rank(f"{section}.rank", cfg.rank, *matrix.shape)
    targets = factor_targets(matrix, cfg.rank, n_actions=None if cfg.form == "V" else mdp.n_actions)

    def fresh():  # the seed's initial weights, the same for pre-training and scratch
        generator = torch.Generator().manual_seed(seed)
        dims = (x.shape[1], x.shape[1], mdp.n_actions, cfg.rank, cfg.hidden)
        return build_uvfa(cfg.arch, cfg.form, "dot", *dims, generator=generator), generator

    model, generator = fresh()
    train_two_stage(
        model,
        x,
        targets.phi,
        x[train],
        targets.psi,
        cfg.pretrain_steps,
        generator=generator,
        lr=cfg.lr,
        batch_size=cfg.batch_size,
        eval_every=cfg.pretrain_steps,
    )
    pretrained = copy.deepcopy(model.state_dict())
    data = data_from_table(values_of_form(q_star, cfg.form)[test], x, x[test])
    floors = split_floors(q_star, mdp, splits, train, cfg.form, cfg.tau)
    schedule = fig12_schedule(cfg)

    def measure(m) -> dict:
        return split_scores(q_table(m, x, x), cfg.form, q_star, mdp, splits, cfg.tau, acted_mse=True)

    rows = []
    for method in ("transfer", "scratch"):
        model, _ = fresh()
        if method == "transfer":
            model.load_state_dict(copy.deepcopy(pretrained), strict=True)
        points = PointEvaluator(schedule[1:], measure)
        results = {0: measure(model)}
        train_e2e(
            model,
            data,
            int(schedule[-1]),
            generator=torch.Generator().manual_seed(30_000 + seed),  # the same minibatches for both methods
            lr=cfg.transfer_lr if method == "transfer" else cfg.lr,
            batch_size=cfg.batch_size,
            eval_fn=points,
            eval_every=points.every,
        )
        results.update(points.results)
        for steps in schedule:
            rows.append(
                {
                    "experiment": section,
                    **row_params(cfg),
                    "seed": seed,
                    "method": method,
                    "samples": int(steps) * cfg.batch_size,
                    "steps": int(steps),
                    **results[int(steps)],
                    "n_train_goals": len(train),
                    "n_test_goals": len(test),
                    **floors,
                }
            )
    return rows, pretrained


# ------------------------------------------------------------------------------------------
# Fig. 9: Algorithm 1 end to end on the 3-room 7x7 LavaWorld (section 5.1)
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Fig9Config(Config):
    """``fig9_horde``: a Horde of demons seeds the data matrix, a rank-n UVFA generalises (Fig. 9, Algorithm 1)."""

    section: ClassVar[str] = "fig9_horde"

    env: str = param("three_rooms_7x7", check_named_env)
    """the world by name, one whose goals are states: a built-in LavaWorld (the paper: three rooms of 7x7) or
    ``four_rooms``."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1)."""
    b1: tuple = param((1000, 3000, 10000, 30000, 100000), check_int_list)
    """the sweep: transitions of the uniform random behaviour policy (Algorithm 1, lines 2-5); one DVC cell each."""
    episode_length: int = param(100, check_positive_int)
    """steps per episode of the behaviour policy (episodes also end on entering lava)."""
    n_demons: int = param(12, check_positive_int)
    """training goals G_T, one tabular demon each (the paper: 12); drawn per seed among the non-lava states, disjoint
    from the test goals, the same for every b1 cell of a seed."""
    test_goals: int = param(25, check_positive_int)
    """unseen test goals (the paper: 25), drawn per seed like the training goals."""
    b2: int = param(1000000, check_positive_int)
    """demon updates (Algorithm 1, lines 6-10), each on a random transition and a random training goal."""
    horde_lr: float = param(0.5, check_half_open_unit)
    """the demons' tabular Q-learning step size, in (0, 1]."""
    rank: int = param(6, check_positive_int, what="an integer >= 1")
    """n (the paper: 6), at most n_demons."""
    balance: bool = True
    """scale the SVD factors (line 17) so that phi_hat and psi_hat have the same RMS whatever b1: phi_hat * (T /
    G)^(1/4) and psi_hat / (T / G)^(1/4) for M (T, G) (the product is unchanged; without it phi_hat shrinks as 1 /
    sqrt(b1) and psi_hat grows)."""
    b3_min: int = param(100, check_positive_int)
    """smallest b3 checkpoint, in regression steps. The b3 checkpoints are b3_points step counts log-spaced from
    b3_min to b3_max and rounded to multiples of b3_min; they are not a sweep: one training run per seed is scored
    at every checkpoint."""
    b3_max: int = 10000
    """largest b3 checkpoint (the length of the training run), a multiple of b3_min."""
    b3_points: int = param(5, check_positive_int)
    """number of b3 checkpoints, log-spaced from b3_min to b3_max."""
    seeds: int = param(3, check_positive_int)
    """seeds 0..seeds-1 in every cell."""
    lr: float = param(0.005, check_positive)
    """Adam learning rate (supplement B)."""
    batch_size: int = param(20, check_positive_int)
    """minibatch size (supplement B)."""
    hidden: int = param(128, check_positive_int)
    """width of the two hidden ReLU layers of phi and of psi (supplement B)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""

    def check_together(self) -> None:
        s = self.section
        if self.rank > self.n_demons:
            raise ConfigError(
                f"{s}.rank: rank {self.rank} exceeds the {self.n_demons} columns (n_demons) of the "
                "data matrix; lower it"
            )
        if self.b3_max < self.b3_min:
            raise ConfigError(f"{s}.b3_max: must be >= b3_min = {self.b3_min}, got {self.b3_max}")
        if self.b3_max % self.b3_min:
            raise ConfigError(f"{s}.b3_max: must be a multiple of b3_min = {self.b3_min}, got {self.b3_max}")
        n_free = int((~make_world(self.env, None, self.gamma).lava).sum())
        if self.n_demons + self.test_goals > n_free:
            raise ConfigError(
                f"{s}.test_goals: n_demons + test_goals = {self.n_demons + self.test_goals} exceeds the "
                f"{n_free} non-lava states of {self.env}"
            )

    def checkpoints(self) -> np.ndarray:
        """(K,) int: the b3 checkpoints, log-spaced from b3_min to b3_max, multiples of b3_min, ascending, unique."""
        points = np.round(np.geomspace(self.b3_min, self.b3_max, self.b3_points) / self.b3_min) * self.b3_min
        return np.unique(points.astype(np.int64))


def fig9_goals(world: World, n_demons: int, n_test: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded, disjoint training goals (n_demons,) and test goals (n_test,) among the non-lava states, each sorted."""
    free = np.flatnonzero(~world.lava)
    if n_demons + n_test > len(free):
        raise ConfigError(
            f"fig9_horde.test_goals: n_demons + test_goals = {n_demons + n_test} exceeds the "
            f"{len(free)} non-lava states"
        )
    pick = np.random.default_rng([seed, 0]).permutation(free)
    return np.sort(pick[:n_demons]), np.sort(pick[n_demons : n_demons + n_test])


@dataclass(frozen=True)
class HordeResult:
    """Algorithm 1, lines 2-16: history (b1 transitions), demons q (G_T, S, A), matrix M (b1, G_T)."""

    history: object
    q: np.ndarray
    matrix: np.ndarray


def horde_stage(
    world: World, goals: np.ndarray, b1: int, b2: int, horde_lr: float, episode_length: int, seed: int
) -> HordeResult:
    """Lines 2-16 of Algorithm 1: a seeded random-walk history, one *tabular* demon per goal trained
    off-policy on b2 random (transition, goal) draws (uvfa.learn.horde.train_horde, over true states: the
    demons are the Horde, not the learner), and M[t, g] = Q_g(s_t, a_t) (uvfa.core.matrix.value_matrix)."""
    from uvfa.core.matrix import value_matrix
    from uvfa.data.experience import random_walk
    from uvfa.learn.horde import draw_updates, train_horde

    history = random_walk(world.mdp, world, int(b1), episode_length, np.random.default_rng([seed, 1]))
    t_draws, g_draws = draw_updates(len(history), len(goals), b2, np.random.default_rng([seed, 2]))
    q = train_horde(history, goals, world.mdp.n_states, world.mdp.n_actions, horde_lr, t_draws, g_draws, progress=False)
    return HordeResult(history, q, value_matrix(q, history.state, history.action))


def _goal_scores(
    q_hat: np.ndarray, q_star: np.ndarray, mdp: TabularMDP, goals: np.ndarray, free: np.ndarray, tau: float
) -> dict:
    """Scores of q_hat (G, S, A) for ``goals`` (G,): ``mse`` over the non-lava states' (s, a) against Q*;
    ``nmse`` that MSE over the variance of Q* on the same entries (1 = no better than their mean, so the paper's
    Fig. 9 scale of 0.4-0.6 reads as a fraction of the variance; an absolute MSE of values in [0, 1] cannot be
    that large); ``policy_quality`` the mean over the goals."""
    truth = q_star[goals][:, free]
    mse = float(((q_hat[:, free] - truth) ** 2).mean())
    var = float(truth.var())
    return {
        "mse": mse,
        "nmse": mse / var if var > 0 else math.nan,
        "policy_quality": float(np.nanmean(policy_quality(q_hat, q_star[goals], mdp, goals, tau))),
    }


def fig9_cell(cfg: Fig9Config, b1: int) -> list[dict]:
    """Algorithm 1 end to end for experience size ``b1``, every seed, scored at every b3 checkpoint.

    Lines 2-16 by :func:`horde_stage` (tabular demons over states); line 17 the rank-n SVD of M (b1, G_T);
    lines 18-24 the two-stage regression (uvfa.learn.training.train_two_stage) of phi(s_t, a_t) (the pixel
    observation of s_t joined with a one-hot of a_t) onto phi_hat_t for random transitions t, and of
    psi(g) (the goal's pixels) onto psi_hat_g for random training goals; line 25 Q = phi . psi.
    One row per seed and checkpoint b3: mse_train / mse_test (over the (s, a) of non-lava states, against
    Q*, on the n_demons training and the test goals), nmse_train / nmse_test (those MSEs over the variance of Q*
    on the same entries), policy_quality_train / _test, and diagnostics:
    demon_mse_train (the demons themselves against Q*), factor_mse_train (the rank-n reconstruction of M
    against Q*, over the history's transitions), coverage (fraction of the non-lava (s, a) pairs in the
    history), phi_loss / psi_loss (mean regression losses since the previous checkpoint).
    Memory: the regression inputs are (b1, H * W * 4 + A) float32.
    """
    import torch

    from uvfa.core.factorise import svd_factorise
    from uvfa.learn.training import train_two_stage
    from uvfa.models.architectures import build_uvfa
    from uvfa.models.networks import state_action_features

    section = "fig9_horde"
    if int(b1) != b1 or b1 < 1:
        raise ConfigError(f"{section}.b1: must be a list of integers >= 1, got {b1!r}")
    torch.set_num_threads(1)
    world = lava_world(cfg.env, cfg.gamma, param=f"{section}.env")
    mdp, q_star, x = world.mdp, world.q_star, world.features("observation")  # x: pixels, section 4.2
    n_s, n_a = mdp.n_states, mdp.n_actions
    free = np.flatnonzero(~world.lava)
    x_sa_all = state_action_features(np.repeat(x, n_a, axis=0), np.tile(np.arange(n_a), n_s), n_a)  # (S * A, F + A)
    checkpoints = cfg.checkpoints()
    b3 = int(checkpoints[-1])
    every = math.gcd(*checkpoints.tolist())  # curve points fall on every checkpoint
    rows = []
    for seed in range(cfg.seeds):
        train, test = fig9_goals(world, cfg.n_demons, cfg.test_goals, seed)
        horde = horde_stage(world, train, int(b1), cfg.b2, cfg.horde_lr, cfg.episode_length, seed)
        h = horde.history
        _check_rank(f"{section}.rank", cfg.rank, *horde.matrix.shape)
        factors = svd_factorise(horde.matrix, cfg.rank)  # line 17
        scale = (horde.matrix.shape[0] / horde.matrix.shape[1]) ** 0.25 if cfg.balance else 1.0
        phi_hat, psi_hat = factors.phi_hat * scale, factors.psi_hat / scale
        visited = np.zeros((n_s, n_a), dtype=bool)
        visited[h.state, h.action] = True
        diagnostics = {
            "coverage": float(visited[free].mean()),
            "demon_mse_train": float(((horde.q[:, free] - q_star[train][:, free]) ** 2).mean()),
            # the rank-n reconstruction of M against Q*, over the history's transitions
            "factor_mse_train": float(((factors.reconstruct() - q_star[train][:, h.state, h.action].T) ** 2).mean()),
        }
        goals = np.concatenate([train, test])
        wanted = set(checkpoints.tolist())
        calls = [0]

        def eval_fn(model):
            calls[0] += 1  # call k comes after update k * every
            if calls[0] * every not in wanted:
                return dict.fromkeys(METRIC_NAMES, math.nan)
            q_hat = q_table(model, x_sa_all, x[goals]).reshape(len(goals), n_s, n_a)
            scored = {
                "train": _goal_scores(q_hat[: len(train)], q_star, mdp, train, free, cfg.tau),
                "test": _goal_scores(q_hat[len(train) :], q_star, mdp, test, free, cfg.tau),
            }
            return {f"{m}_{split}": scored[split][m] for m in ("mse", "nmse", "policy_quality") for split in scored}

        generator = torch.Generator().manual_seed(seed)
        model = build_uvfa(
            "two_stream", "V", "dot", x_sa_all.shape[1], x.shape[1], None, cfg.rank, cfg.hidden, generator=generator
        )  # line 18: phi on (observation, action) inputs, psi on goal pixels
        x_rows = state_action_features(x[h.state], h.action, n_a)
        curve = train_two_stage(
            model,
            x_rows,
            phi_hat,
            x[train],
            psi_hat,
            b3,
            generator=generator,
            lr=cfg.lr,
            batch_size=cfg.batch_size,
            eval_fn=eval_fn,
            eval_every=every,
        )
        step_of = {int(st): i for i, st in enumerate(curve.step)}
        previous = 0
        for step in checkpoints:
            i = step_of[int(step)]
            rows.append(
                {
                    "experiment": section,
                    **row_params(cfg),
                    "b1": int(b1),
                    "b3": int(step),
                    "seed": seed,
                    **{n: float(curve.metrics[n][i]) for n in METRIC_NAMES},
                    **diagnostics,
                    "phi_loss": float(curve.metrics["phi_loss"][previous : i + 1].mean()),
                    "psi_loss": float(curve.metrics["psi_loss"][previous : i + 1].mean()),
                }
            )
            previous = i + 1
    return rows


# ------------------------------------------------------------------------------------------
# Fig. 2: t-SNE of the state and goal embeddings of the 1-room LavaWorld (sections 3, 4.1)
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Fig2Config(Config):
    """``fig2_embeddings``: low-rank embeddings of V* and their t-SNE maps (Fig. 2, section 4.1)."""

    section: ClassVar[str] = "fig2_embeddings"

    env: str = param("one_room_7x7", check_named_env)
    """the world by name, one whose goals are states: a built-in LavaWorld (the paper: one room) or ``four_rooms``."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1)."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n of the truncated SVD of the S x G matrix V*(s, g) = max_a Q*_g(s, a) (every state a goal)."""
    perplexity: float = param(5.0, check_positive)
    """sklearn t-SNE perplexity (capped at (points - 1) / 3)."""
    tsne_iterations: int = param(2000, check_at_least, 250, why="sklearn's minimum")
    """sklearn t-SNE iterations (max_iter), >= 250."""
    tsne_seed: int = param(0, check_seed)
    """t-SNE seed (exact method, so the map is a fixed function of the seed)."""


def state_colours(world: World) -> np.ndarray:
    """(S, 4) RGBA: a colour per state from its position (row: red, column: blue, room: green); lava black.

    The same array colours a state and the goal that is that state, so the panels of Fig. 2 correspond."""
    rooms, r, c = (world.cells[:, i].astype(np.float64) for i in range(3))
    red = 0.1 + 0.8 * r / max(world.height - 1, 1)
    blue = 0.1 + 0.8 * c / max(world.width - 1, 1)
    green = 0.2 + 0.6 * rooms / max(world.n_rooms - 1, 1) if world.n_rooms > 1 else np.full_like(r, 0.55)
    rgba = np.stack([red, green, blue, np.ones_like(r)], axis=1)
    rgba[world.lava, :3] = 0.0
    return rgba


def _tsne(points: np.ndarray, cfg: Fig2Config) -> np.ndarray:
    from sklearn.manifold import TSNE

    perplexity = min(cfg.perplexity, (len(points) - 1) / 3.0)
    tsne = TSNE(
        n_components=2,
        perplexity=perplexity,
        method="exact",
        init="pca",
        random_state=cfg.tsne_seed,
        max_iter=cfg.tsne_iterations,
    )
    return tsne.fit_transform(points.astype(np.float64))


def fig2_embeddings(cfg: Fig2Config) -> dict:
    """Rank-n SVD of V* (S x G, G = S), V* ~ phi_hat psi_hat^T, and 2-D t-SNE maps of phi_hat and psi_hat.

    Returns: terrain (R, H, W), cells (S, 3), lava (S,) bool, v_star (S, S) [s, g], phi_hat (S, n),
    psi_hat (S, n), state_xy (S, 2) (NaN on lava: a lava state reaches no goal, so its row of V* and its
    phi_hat are 0 and t-SNE would pile them up on one point), goal_xy (S, 2) (lava goals included),
    colours (S, 4) (:func:`state_colours`, shared by both maps), edges (E, 2) the pairs of distinct
    non-lava states one move apart (s < s'; a move onto the door joins the entry cell), singular_values.
    """
    from uvfa.core.factorise import svd_factorise

    section = "fig2_embeddings"
    world = lava_world(cfg.env, cfg.gamma, param=f"{section}.env")
    mdp, q_star = world.mdp, world.q_star
    v = q_star.max(axis=2).T  # (S, G): V*_g(s)
    _check_rank(f"{section}.rank", cfg.rank, *v.shape)
    factors = svd_factorise(v, cfg.rank)
    src = np.repeat(np.arange(mdp.n_states), mdp.n_actions)
    dst = mdp.next_state.reshape(-1)
    pairs = np.stack([np.minimum(src, dst), np.maximum(src, dst)], axis=1)
    lava = world.lava
    edges = np.unique(pairs[(src != dst) & ~lava[src] & ~lava[dst]], axis=0)
    state_xy = np.full((world.n_states, 2), np.nan)
    state_xy[~lava] = _tsne(factors.phi_hat[~lava], cfg)  # lava rows of V* are all 0: one point, left out
    return {
        "terrain": world.terrain,
        "cells": world.cells,
        "lava": lava,
        "v_star": v,
        "phi_hat": factors.phi_hat,
        "psi_hat": factors.psi_hat,
        "state_xy": state_xy,
        "goal_xy": _tsne(factors.psi_hat, cfg),
        "colours": state_colours(world),
        "edges": edges,
        "singular_values": factors.singular_values,
    }


# ------------------------------------------------------------------------------------------
# Fig. 13: matrix completion of V* (or Q*) on the 2-room LavaWorld (section 4.1, appendix)
# ------------------------------------------------------------------------------------------

#: Fig. 13's worlds: a built-in LavaWorld or ``lava_file`` (a LavaWorld layout file)
FIG13_ENVS = STATE_GOAL_NAMES  # the registry's worlds whose goals are states (a file's world too, layout_file)


@dataclass(frozen=True)
class Fig13Config(WorldConfig):
    """``fig13_completion``: the data matrix of V* (or Q*), an observed subset, and its rank-n completion (Fig. 13)."""

    section: ClassVar[str] = "fig13_completion"

    env: str = param("two_rooms_7x7", check_choice, FIG13_ENVS)
    """the world, a registered one whose goals are states: a built-in LavaWorld (``two_rooms_7x7``, two rooms of
    7x7, the default; ``one_room_7x7``, ``three_rooms_7x7``, ``two_rooms_10x10``), ``four_rooms``, or ``lava_file`` /
    ``file`` (a layout file, ``layout_file``)."""
    layout_file: str = "../layouts/example.txt"
    """the layout file when env is ``lava_file``: a path relative to experiments/ (where the stage runs). Its stage
    depends on this file whatever the world (dvc.yaml names it), so it must exist."""
    gamma: float = param(0.9, check_open_unit)
    """external discount gamma_ext, in (0, 1)."""
    form: str = param("V", check_choice, FORMS)
    """``V``: the S x G matrix of V*(s, g) (section 4.1's matrix of (s, g) pairs), acted on through the world's model
    (one-step lookahead); ``Q``: the (S * A) x G matrix of Q*(s, a, g)."""
    lava_goals: bool = param(False, check_flag)
    """whether lava cells count as goals (columns of the matrix, and in the policy-quality average); the paper does
    not say; false: they are not goals (they stay states, rows)."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n, the completion rank."""
    sparsity: float = param(0.5, check_fraction)
    """fraction of the matrix's entries hidden, in [0, 1)."""
    method: str = param("als", check_choice, COMPLETION_METHODS)
    """completion method (uvfa.experiments.completion.complete_factors): ``als`` (the default), ``optspace``,
    ``masked_sgd`` or ``svd_zero_fill``."""
    iterations: int = param(50, check_positive_int)
    """iteration budget of ``als`` (sweeps) and ``optspace`` (cleaning steps); not read by ``masked_sgd``."""
    ridge: float = param(0.05, check_positive)
    """``als``'s ridge penalty on the embeddings (as Figs. 5 and 6)."""
    steps: int = param(2000, check_positive_int)
    """Adam steps of ``masked_sgd`` (its own budget, not ``iterations``)."""
    seed: int = param(0, check_seed)
    """seed of the mask and the method."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""


def fig13_completion(cfg: Fig13Config) -> dict:
    """Hide ``sparsity`` of the matrix of ``cfg.form`` (uvfa.experiments.completion.completion_matrix: V form
    M[s, g] = V*_g(s); Q form M[s * A + a, g] = Q*_g(s, a)) and complete it at rank n from the rest.

    Returns: matrix (R, G), mask (R, G) bool (True = observed), phi_hat (R, n), psi_hat (G, n), reconstruction =
    phi_hat @ psi_hat.T (the paper's phi_hat^T psi_hat), goals (G,) the goal states of the columns, form, n_actions,
    the scalars of uvfa.experiments.completion.completion_scores (policy_quality, mse_hidden, mse_observed, mse_all,
    mse_q_all) and floors (the ``floor_<name>_all`` columns of uvfa.core.metrics.split_floors).
    """
    section = "fig13_completion"
    world = experiment_world(section, cfg.env, cfg.layout_file, cfg.gamma)
    mdp, q_star = world.mdp, world.q_star
    goals = goal_candidates(world, cfg.lava_goals)
    matrix = completion_matrix(q_star, goals, cfg.form)
    _check_rank(f"{section}.rank", cfg.rank, *matrix.shape)
    mask = draw_mask(matrix.shape, cfg.sparsity, cfg.seed, param=f"{section}.sparsity")
    factors = complete_factors(
        cfg.method, matrix, mask, cfg.rank, cfg.seed, iterations=cfg.iterations, ridge=cfg.ridge, steps=cfg.steps
    )
    recon = factors.reconstruct()
    return {
        "matrix": matrix,
        "mask": mask,
        "phi_hat": factors.phi_hat,
        "psi_hat": factors.psi_hat,
        "reconstruction": recon,
        "goals": goals,
        "form": cfg.form,
        "n_actions": mdp.n_actions,
        **completion_scores(recon, matrix, mask, q_star, mdp, goals, cfg.form, cfg.tau),
        "floors": split_floors(q_star, mdp, {"all": goals}, goals, cfg.form, cfg.tau),
    }


#: section name -> config class, for uvfa.core.config.from_mapping.
LAVA_EXPERIMENTS = {
    "fig2_embeddings": Fig2Config,
    "lava_fig3_learning_curves": LavaFig3Config,
    "lava_fig7_interpolation": LavaFig7Config,
    "fig9_horde": Fig9Config,
    "fig12_transfer": Fig12Config,
    "fig13_completion": Fig13Config,
}
