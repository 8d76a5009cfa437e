"""Interpolation to unseen goals (Fig. 7, section 4.2): two-stage training on a random half of the goals, test on
the rest.

Two sections share stage 1 and stage 2 (:func:`two_stage_fit`: the rank-n SVD of the training goals' data matrix,
uvfa.experiments.common.two_stage_start, then phi and psi regressed onto its factors) and differ in what a cell
sweeps: ``fig7_interpolation`` (:class:`Fig7Config`, four-rooms by default) sweeps the architecture, and each training
run is scored at every curve point of ``samples`` on its way (uvfa.experiments.common.PointEvaluator);
``lava_fig7_interpolation`` (:class:`LavaFig7Config`, the 1-room 7x7 LavaWorld, pixel inputs) sweeps the samples, a
fresh run per cell for every architecture, with section 3.1's optional end-to-end fine-tuning after stage 2.

``lava_fig7_interpolation`` takes any registered world, a gym world whose goals are sets of states included
(``minigrid_empty_5x5``: 34 states, 9 goals; Q* is (G, S, A), the splits draw goal indices): there psi reads
``goal_set_features`` of the goal (a goal has no one observation to share phi's ``features``), so
``partially_symmetric``, whose psi shares phi's first layer, is refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pandas as pd

from uvfa.core.errors import ConfigError
from uvfa.core.goals import split_candidates
from uvfa.core.metrics import FORMS, split_floors, split_scores, values_of_form
from uvfa.core.validate import (
    Fields,
    check_choice,
    check_each,
    check_int_list,
    check_nonempty,
    param,
)
from uvfa.envs.world import FEATURE_KINDS, World
from uvfa.experiments.common import (
    SHARING_ARCHS,
    TWO_STREAM_ARCHS,
    ExperimentFields,
    PointEvaluator,
    Sweep,
    WorldConfig,
    check_forms,
    check_goal_set_arch,
    check_samples,
    experiment_world,
    goal_inputs,
    q_table,
    row_params,
    rows_only,
    two_stage_start,
)
from uvfa.plots import four_rooms as four_rooms_plots
from uvfa.plots import lavaworld as lava_plots

__all__ = [
    "FIG7",
    "LAVA_FIG7",
    "fig7_report",
    "lava_fig7_report",
    "FIG7_ARCHS",
    "Fig7Config",
    "LavaFig7Config",
    "fig7_cell",
    "lava_fig7_cell",
    "two_stage_fit",
]

#: Fig. 7's architectures, the two-stream kinds that two-stage training fits with separate phi and psi targets
FIG7_ARCHS = TWO_STREAM_ARCHS

#: the rank of both Fig. 7 sections
_rank = Fields.rank.variant(suffix=" (section 4.2: 7)")
#: what fig7_interpolation's state and goal inputs say of the architectures
_TWO_STREAM_ONLY = "; for ``two_stream`` (``partially_symmetric`` takes ``shared_features``)"


@dataclass(frozen=True)
class Fig7Config(WorldConfig):
    """``fig7_interpolation``: two-stage training on a random half of the goals, test on the rest (Fig. 7,
    section 4.2); the sweep is the architecture, the forms and the curve points run inside each cell."""

    section: ClassVar[str] = "fig7_interpolation"

    archs: tuple = param(FIG7_ARCHS, check_each, check_choice, FIG7_ARCHS)
    """the sweep: ``two_stream`` (separate MLPs, section 4.2's literal setting) and ``partially_symmetric``
    (phi and psi share their first layer, section 3; needs the same features for states and goals:
    ``shared_features``); one DVC cell each."""
    env: str = ExperimentFields.world()
    layout_file: str = ExperimentFields.layout_file()
    gamma: float = Fields.gamma()
    lava_goals: bool = ExperimentFields.lava_goals()
    forms: tuple = param(("V", "Q"), check_forms)
    """the UVFA forms trained in each cell: ``V`` (V(s, g), acted on through the model's one-step lookahead)
    and ``Q`` (Q(s, a, g)); each its own rows (``form`` column)."""
    samples: tuple = param((100, 300, 1000, 3000, 10000, 30000), check_samples)
    """the curve points: regression samples seen (steps = ceil(samples / batch_size)); one training run per
    seed goes to the largest, with a row at each point."""
    train_goal_fraction: float = Fields.train_goal_fraction()
    rank: int = _rank()
    seeds: int = ExperimentFields.seeds()
    state_features: str = ExperimentFields.state_features(suffix=_TWO_STREAM_ONLY)
    goal_features: str = ExperimentFields.goal_features(suffix=_TWO_STREAM_ONLY)
    shared_features: str = param("observation", check_choice, FEATURE_KINDS)
    """partially_symmetric's input of both phi and psi (the shared first layer needs one kind):
    ``observation`` (pixel states and goals, section 4.2) | ``onehot`` | ``coords``."""
    lr: float = Fields.lr()
    batch_size: int = Fields.batch_size()
    hidden: int = Fields.hidden()
    tau: float = Fields.tau()

    def inputs(self, world: World, arch: str) -> tuple[np.ndarray, np.ndarray, str, str]:
        """(x_states, x_goals, state kind, goal kind) of ``arch``: a partially symmetric model gets
        ``shared_features`` for both, a two-stream one ``state_features`` and ``goal_features``."""
        state_kind, goal_kind = self.state_features, self.goal_features
        if arch in SHARING_ARCHS:
            state_kind = goal_kind = self.shared_features
        return world.features(state_kind), world.goal_features(goal_kind), state_kind, goal_kind


@dataclass(frozen=True)
class LavaFig7Config(WorldConfig):
    """``lava_fig7_interpolation``: two-stream UVFAs, two-stage training, pixel goals (Fig. 7, section 4.2).

    Every cell trains each form (``forms``) with each architecture (``archs``): the paper's separate MLPs for phi
    and psi, and section 3's partially symmetric one (phi and psi share their first layer), which section 4.3 names
    as what carries what phi learns of states over to psi's unseen goals.
    """

    section: ClassVar[str] = "lava_fig7_interpolation"

    env: str = ExperimentFields.world("one_room_7x7")
    layout_file: str = ExperimentFields.layout_file()
    gamma: float = Fields.gamma()
    samples: tuple = param((100, 300, 1000, 3000, 10000, 20000), check_int_list)
    """the sweep: regression samples seen (steps = ceil(samples / batch_size)); one DVC cell each (the paper's axis
    runs to 1e5; 2e4 keeps the whole figure, 4 models x 10 seeds per cell, within ~8 minutes of one core)."""
    archs: tuple = param(FIG7_ARCHS, check_nonempty, "architecture", check_choice, FIG7_ARCHS)
    """architectures trained in every cell (an ``arch`` column): ``two_stream`` (separate three-layer MLPs, the
    paper's Fig. 7), ``partially_symmetric`` (phi and psi share their first layer, section 3; refused where goals
    are sets of states)."""
    forms: tuple = param(FORMS, check_forms)
    """UVFA forms trained in every cell (a ``form`` column): ``V`` = V(s, g), stage 1 the S x G matrix of V*
    (section 4.1), acted on through the world's deterministic model (one-step lookahead,
    uvfa.core.metrics.q_of_form); ``Q`` = Q(s, a, g), stage 1 the (S * A) x G matrix of Q*, phi has A heads."""
    features: str = ExperimentFields.same_features(suffix="; ``partially_symmetric`` needs one kind for both")
    goal_set_features: str = ExperimentFields.goal_set_features()
    lava_goals: bool = ExperimentFields.lava_goals()
    train_goal_fraction: float = Fields.train_goal_fraction()
    rank: int = _rank()
    seeds: int = ExperimentFields.seeds()
    fine_tune_steps: int = ExperimentFields.fine_tune_steps(suffix=" (0 = none, the paper's Fig. 7)")
    lr: float = Fields.lr()
    batch_size: int = Fields.batch_size()
    hidden: int = Fields.hidden()
    tau: float = Fields.tau()

    def check_together(self) -> None:
        super().check_together()
        for arch in self.archs:
            check_goal_set_arch(f"{self.section}.archs", arch, self.env)

    def inputs(self, world: World, arch: str) -> tuple[np.ndarray, np.ndarray, str, str]:
        """(x_states (S, F), x_goals (G, F_g), state kind, goal kind): every architecture takes ``features`` for
        states and for goals that are states (x, x); where goals are sets of states psi reads
        ``goal_set_features`` (uvfa.experiments.common.goal_inputs)."""
        x = world.features(self.features)
        goal_kind = self.features if world.goals_are_states else self.goal_set_features
        return x, goal_inputs(world, x, self.goal_set_features), self.features, goal_kind


def two_stage_fit(
    cfg: Fig7Config | LavaFig7Config,
    arch: str,
    form: str,
    x_states: np.ndarray,
    x_goals: np.ndarray,
    q_star: np.ndarray,
    train: np.ndarray,
    seed: int,
    n_actions: int,
    steps: int,
    eval_fn=None,
    eval_every: int | None = None,
    fine_tune_steps: int = 0,
):
    """Two-stage training (section 3.1, Algorithm 1 lines 17-24) of a fresh ``arch`` model of ``form`` (torch seed
    ``seed``): stage 1 the rank-n SVD of the training goals' data matrix (uvfa.experiments.common.two_stage_start),
    stage 2 phi regressed onto its phi targets from every state's input ``x_states`` and psi onto its psi targets from
    the training goals' inputs, ``steps`` updates (``eval_fn`` called every ``eval_every``, default: at the end);
    then ``fine_tune_steps`` of end-to-end fine-tuning on the training goals' ground truth of ``form``, from the same
    generator. ``cfg`` gives rank, hidden, lr and batch_size; errors name ``<section>.archs`` / ``<section>.rank``.
    Returns the model."""
    from uvfa.learn.training import data_from_table, train_e2e, train_two_stage

    section = cfg.section
    model, targets, generator = two_stage_start(
        arch,
        form,
        x_states,
        x_goals,
        q_star,
        train,
        cfg.rank,
        cfg.hidden,
        seed,
        n_actions,
        arch_param=f"{section}.archs",
        rank_param=f"{section}.rank",
    )
    train_two_stage(
        model,
        x_states,
        targets.phi,
        x_goals[train],
        targets.psi,
        steps,
        generator=generator,
        lr=cfg.lr,
        batch_size=cfg.batch_size,
        eval_fn=eval_fn,
        eval_every=eval_every or max(steps, 1),
    )
    if fine_tune_steps:
        data = data_from_table(values_of_form(q_star[train], form), x_states, x_goals[train])
        train_e2e(
            model,
            data,
            fine_tune_steps,
            generator=generator,
            lr=cfg.lr,
            batch_size=cfg.batch_size,
            eval_every=fine_tune_steps,
        )
    return model


def fig7_cell(cfg: Fig7Config, arch: str) -> list[dict]:
    """Interpolation (section 4.2): two-stage training on a random half of the goals, test on the other half.

    For each form and seed: stage 1 on the training goals' matrix, stage 2 up to the largest ``samples``, a row at
    each curve point (the same training run, so a point equals training for that many samples alone). Rows:
    arch, form, the inputs used, samples, steps, seed, mse/policy_quality on train and test goals, floors.
    """
    import torch

    section = cfg.section
    check_choice(f"{section}.archs", arch, FIG7_ARCHS)
    torch.set_num_threads(1)
    world = experiment_world(section, cfg.env, cfg.layout_file, cfg.gamma)
    mdp, q_star = world.mdp, world.q_star
    candidates = world.goal_candidates(cfg.lava_goals)
    x_states, x_goals, state_kind, goal_kind = cfg.inputs(world, arch)
    steps_of = {int(s): -(-int(s) // cfg.batch_size) for s in cfg.samples}
    rows = []
    for form in cfg.forms:
        for seed in range(cfg.seeds):
            train, test = split_candidates(
                candidates, cfg.train_goal_fraction, seed, param=f"{section}.train_goal_fraction"
            )
            splits = {"train": train, "test": test}
            points = PointEvaluator(
                steps_of.values(),
                lambda m: split_scores(q_table(m, x_states, x_goals), form, q_star, mdp, splits, cfg.tau),
            )
            two_stage_fit(
                cfg,
                arch,
                form,
                x_states,
                x_goals,
                q_star,
                train,
                seed,
                mdp.n_actions,
                max(points.points),
                eval_fn=points,
                eval_every=points.every,
            )
            floors = split_floors(q_star, mdp, splits, train, form, cfg.tau)
            for samples, steps in sorted(steps_of.items()):
                rows.append(
                    {
                        "experiment": section,
                        **row_params(cfg),
                        "arch": arch,
                        "form": form,
                        "state_input": state_kind,
                        "goal_input": goal_kind,
                        "samples": samples,
                        "steps": steps,
                        "seed": seed,
                        **points.results[steps],
                        **floors,
                    }
                )
    return rows


def lava_fig7_cell(cfg: LavaFig7Config, samples: int) -> list[dict]:
    """Interpolation (section 4.2). Per seed, training goals a random half of the goals (World.goal_candidates: the
    goal states, or a gym world's goal indices; uvfa.core.goals.split_candidates); per form and architecture, a fresh
    run of :func:`two_stage_fit`: stage 1 the rank-n SVD of the data matrix of all states and the training goals
    (uvfa.core.matrix.data_matrix of Q* (G, S, A): V* as (s, g) for V, Q* as ((s, a), g) for Q), stage 2 phi (state
    input -> n, or A x n for Q) and psi (goal input -> n) regressed for ceil(samples / batch_size) steps, then
    ``fine_tune_steps`` of fine-tuning.

    One row per seed, form and architecture: MSE and mean policy quality on training and on test goals
    (uvfa.core.metrics.split_scores), and the floors of both splits (uvfa.core.metrics.split_floors: the uniform
    policy, a goal-blind psi, and for V the lookahead of V_hat = 0).
    """
    import torch

    section = cfg.section
    if int(samples) != samples or samples < 1:
        raise ConfigError(f"{section}.samples: must be a list of integers >= 1, got {samples!r}")
    torch.set_num_threads(1)
    world = experiment_world(section, cfg.env, cfg.layout_file, cfg.gamma)
    for arch in cfg.archs:  # as the config checks, before any training, whatever built cfg
        check_goal_set_arch(f"{section}.archs", arch, cfg.env)
    mdp, q_star = world.mdp, world.q_star
    candidates = world.goal_candidates(cfg.lava_goals)
    inputs = {arch: cfg.inputs(world, arch) for arch in cfg.archs}
    steps = -(-int(samples) // cfg.batch_size)
    rows = []
    for seed in range(cfg.seeds):
        train, test = split_candidates(
            candidates, cfg.train_goal_fraction, seed, param=f"{section}.train_goal_fraction"
        )
        splits = {"train": train, "test": test}
        for form in cfg.forms:
            floors = split_floors(q_star, mdp, splits, train, form, cfg.tau)
            for arch in cfg.archs:
                x_states, x_goals, _, _ = inputs[arch]
                model = two_stage_fit(
                    cfg,
                    arch,
                    form,
                    x_states,
                    x_goals,
                    q_star,
                    train,
                    seed,
                    mdp.n_actions,
                    steps,
                    fine_tune_steps=cfg.fine_tune_steps,
                )
                table = q_table(model, x_states, x_goals)
                rows.append(
                    {
                        "experiment": section,
                        **row_params(cfg),
                        "samples": int(samples),
                        "steps": steps,
                        "seed": seed,
                        "arch": arch,
                        "form": form,
                        **split_scores(table, form, q_star, mdp, splits, cfg.tau, acted_mse=True),
                        "n_train_goals": len(train),
                        "n_test_goals": len(test),
                        **floors,
                    }
                )
    return rows


def fig7_report(out: Path, results: pd.DataFrame, cell_files) -> None:
    """Fig. 7 on four-rooms: policy quality and MSE on training and test goals against the samples seen."""
    four_rooms_plots.interpolation(out / "fig7_interpolation.png", results)


def lava_fig7_report(out: Path, results: pd.DataFrame, cell_files) -> None:
    """Fig. 7 on LavaWorld, drawn like the paper's panel."""
    lava_plots.fig7(out / "fig7_interpolation.png", results)


#: the sweeps of this protocol (uvfa.experiments.registry lists them)
FIG7 = Sweep(
    Fig7Config,
    "archs",
    str,
    rows_only(fig7_cell),
    "arch",
    "{}.csv",
    "fig7_interpolation",
    ("arch", "form", "samples", "seed"),
    fig7_report,
)
LAVA_FIG7 = Sweep(
    LavaFig7Config,
    "samples",
    int,
    rows_only(lava_fig7_cell),
    "samples",
    "samples_{}.csv",
    "fig7_interpolation/lavaworld",
    ("samples", "form", "arch", "seed"),
    lava_fig7_report,
)
