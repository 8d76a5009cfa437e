"""Supervised learning curves (Fig. 3, section 3.1): two-stage against end-to-end training on the same data.

Three methods, one DVC cell each (:data:`FIG3_METHODS`): ``e2e_concat`` (an MLP of the concatenated state and goal
inputs, trained end to end), ``e2e_dot`` (a two-stream dot-product UVFA trained end to end) and ``two_stage_dot``
(the same UVFA trained in two stages: the rank-n SVD of the training goals' data matrix, then phi and psi regressed
onto its factors). The data are the ground truth of every state (V*, or Q* of every (s, a)) for the training goals, a
seeded random fraction of the goals; the curves score the training and the test goals.

Two sections run the one cell function :func:`fig3_cell`: ``fig3_learning_curves`` (:class:`Fig3Config`, the
four-rooms default) and ``lava_fig3_learning_curves`` (:class:`LavaFig3Config`, the 2-room 7x7 LavaWorld and pixel
inputs). Where their rows differ, each config says so once, in its ClassVars and :meth:`inputs`.

Both take any registered world, a gym world whose goals are sets of states included (``minigrid_empty_5x5``: 34
states, 9 goals): Q* is (G, S, A) and the splits draw goal indices. There ``fig3_learning_curves``' psi reads
``goal_features`` of the goal (World.goal_features) and ``lava_fig3_learning_curves``' reads ``goal_set_features``
(a goal has no one observation to share phi's ``features``).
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
    SharedField,
    check_each,
    check_positive_int,
    param,
)
from uvfa.data.io import read_csvs, write_csv
from uvfa.envs.world import World
from uvfa.experiments.common import (
    CellResult,
    ExperimentFields,
    Sweep,
    WorldConfig,
    check_forms,
    experiment_world,
    goal_inputs,
    q_table,
    row_params,
    two_stage_start,
)
from uvfa.plots import four_rooms as four_rooms_plots
from uvfa.plots import lavaworld as lava_plots

__all__ = [
    "FIG3",
    "LAVA_FIG3",
    "fig3_report",
    "lava_fig3_report",
    "FIG3_METHODS",
    "Fig3Config",
    "LavaFig3Config",
    "check_fig3_method",
    "fig3_cell",
]

FIG3_METHODS = ("e2e_concat", "e2e_dot", "two_stage_dot")


def check_fig3_method(param: str, value: str) -> None:
    """One method of the Fig. 3 sweep (:data:`FIG3_METHODS`)."""
    if value not in FIG3_METHODS:
        raise ConfigError(f"{param}: each must be one of {', '.join(FIG3_METHODS)}, got {value!r}")


#: the fields both Fig. 3 sections have in these words
_methods = SharedField(
    FIG3_METHODS,
    check_each,
    check_fig3_method,
    doc="the sweep: ``e2e_concat``, ``e2e_dot``, ``two_stage_dot``; one DVC cell each.",
)
_rank = Fields.rank.variant(suffix=" of the two-stream models")


@dataclass(frozen=True)
class Fig3Config(WorldConfig):
    """``fig3_learning_curves``: e2e concat, e2e two-stream dot and two-stage dot on the same data (Fig. 3).

    Data: V* (form V) or Q* (form Q) of the training goals (a random half, per seed), every state; curves on
    training and test goals.
    """

    section: ClassVar[str] = "fig3_learning_curves"
    #: the runs of a cell in order: every seed of a form (form-major), or every form of a seed (seed-major)
    seed_major: ClassVar[bool] = False
    #: the score columns of a row, in order (uvfa.core.metrics.split_scores' names)
    metrics: ClassVar[tuple[str, ...]] = ("mse_train", "mse_test", "policy_quality_train", "policy_quality_test")
    #: whether a row counts its training and test goals (``n_train_goals``, ``n_test_goals``)
    goal_counts: ClassVar[bool] = False
    #: whether a timing row carries stage 1's seconds (``factorise_seconds``)
    timed_stage1: ClassVar[bool] = False

    methods: tuple = _methods()
    env: str = ExperimentFields.world()
    layout_file: str = ExperimentFields.layout_file()
    gamma: float = Fields.gamma()
    lava_goals: bool = ExperimentFields.lava_goals()
    forms: tuple = param(("V", "Q"), check_forms)
    """the UVFA forms, each its own curves (``form`` column): ``V`` (acted on through the model's lookahead),
    ``Q``."""
    train_goal_fraction: float = Fields.train_goal_fraction()
    rank: int = _rank()
    seeds: int = ExperimentFields.seeds()
    steps: int = param(1000, check_positive_int)
    """training updates (minibatches)."""
    eval_every: int = ExperimentFields.eval_every()
    state_features: str = ExperimentFields.state_features()
    goal_features: str = ExperimentFields.goal_features()
    lr: float = Fields.lr()
    batch_size: int = Fields.batch_size()
    hidden: int = Fields.hidden()
    tau: float = Fields.tau()

    def inputs(self, world: World) -> tuple[np.ndarray, np.ndarray]:
        """(x_states, x_goals): phi's input of every state, psi's of every goal."""
        return world.features(self.state_features), world.goal_features(self.goal_features)


@dataclass(frozen=True)
class LavaFig3Config(WorldConfig):
    """``lava_fig3_learning_curves``: e2e concat, e2e two-stream dot and two-stage dot (Fig. 3, section 3.1).

    The data are the ground truth of every state (V*, or Q* of every (s, a)) for the training goals; curves on
    training and test goals, for each form.
    """

    section: ClassVar[str] = "lava_fig3_learning_curves"
    seed_major: ClassVar[bool] = True
    #: split_scores with ``acted_mse``: the MSE of the values acted on (``mse_q``) beside each split's MSE
    metrics: ClassVar[tuple[str, ...]] = (
        "mse_train",
        "mse_q_train",
        "policy_quality_train",
        "mse_test",
        "mse_q_test",
        "policy_quality_test",
    )
    goal_counts: ClassVar[bool] = True
    timed_stage1: ClassVar[bool] = True

    env: str = ExperimentFields.world("two_rooms_7x7")
    layout_file: str = ExperimentFields.layout_file()
    gamma: float = Fields.gamma()
    methods: tuple = _methods()
    forms: tuple = param(FORMS, check_forms)
    """UVFA forms trained in every cell (a ``form`` column): ``V`` = V(s, g), acted on through the world's
    deterministic model (one-step lookahead, uvfa.core.metrics.q_of_form), ``Q`` = Q(s, a, g) (phi has A heads)."""
    features: str = ExperimentFields.same_features()
    goal_set_features: str = ExperimentFields.goal_set_features()
    lava_goals: bool = ExperimentFields.lava_goals()
    train_goal_fraction: float = Fields.train_goal_fraction()
    rank: int = _rank()
    seeds: int = ExperimentFields.seeds(suffix=" (the paper: 10, min and max shown)")
    steps: int = param(1000, check_positive_int)
    """training updates (minibatches) of every run (10 seeds x 2 forms per method cell: 1000 keeps the whole figure
    within ~8 minutes of one core; two-stage training has levelled off by then, end-to-end has not)."""
    eval_every: int = ExperimentFields.eval_every()
    lr: float = Fields.lr()
    batch_size: int = Fields.batch_size()
    hidden: int = Fields.hidden()
    tau: float = Fields.tau()

    def inputs(self, world: World) -> tuple[np.ndarray, np.ndarray]:
        """(x_states (S, F), x_goals (G, F_g)): ``features`` for states and for goals that are states (x, x);
        where goals are sets of states, psi reads ``goal_set_features`` (uvfa.experiments.common.goal_inputs)."""
        x = world.features(self.features)
        return x, goal_inputs(world, x, self.goal_set_features)


def fig3_cell(cfg: Fig3Config | LavaFig3Config, method: str) -> tuple[list[dict], list[dict]]:
    """Learning curves of one method for every form and seed (Fig. 3; section 3.1's V(s, g) and Q(s, a, g)).

    Per seed, training goals a random ``train_goal_fraction`` of the goal candidates (World.goal_candidates,
    uvfa.core.goals.split_candidates), the rest test goals. ``two_stage_dot``: stage 1 the rank-n SVD of the training
    goals' data matrix (uvfa.experiments.common.two_stage_start), stage 2 phi and psi regressed onto its factors;
    the e2e methods: every (state, training goal) entry of the ground truth, regressed end to end.

    Returns metric rows (deterministic; one per form, seed and curve point: step, samples, loss, the config's
    :attr:`~Fig3Config.metrics` of uvfa.core.metrics.split_scores on training and test goals, for
    ``lava_fig3_learning_curves`` the goal counts, and the floors of both splits, uvfa.core.metrics.split_floors) and
    timing rows (method, form, seed, step, seconds of training up to the point, evaluation excluded; for
    ``lava_fig3_learning_curves`` also ``factorise_seconds``, two_stage_dot's stage 1 timed apart, as the paper omits
    it from its plots: the data matrix and its SVD; 0 for the e2e methods).
    """
    import torch

    from uvfa.learn.training import data_from_table, train_e2e, train_two_stage
    from uvfa.models.architectures import build_uvfa

    section = cfg.section
    check_fig3_method(f"{section}.methods", method)
    torch.set_num_threads(1)
    world = experiment_world(section, cfg.env, cfg.layout_file, cfg.gamma)
    mdp, q_star = world.mdp, world.q_star
    x_states, x_goals = cfg.inputs(world)
    candidates = world.goal_candidates(cfg.lava_goals)
    seeds = range(cfg.seeds)
    if cfg.seed_major:
        runs = [(form, seed) for seed in seeds for form in cfg.forms]
    else:
        runs = [(form, seed) for form in cfg.forms for seed in seeds]
    acted_mse = any(name.startswith("mse_q_") for name in cfg.metrics)
    rows, timings = [], []
    for form, seed in runs:
        train, test = split_candidates(
            candidates, cfg.train_goal_fraction, seed, param=f"{section}.train_goal_fraction"
        )
        splits = {"train": train, "test": test}

        def eval_fn(model, form=form, splits=splits):
            table = q_table(model, x_states, x_goals)
            return split_scores(table, form, q_star, mdp, splits, cfg.tau, acted_mse=acted_mse)

        common = dict(lr=cfg.lr, batch_size=cfg.batch_size, eval_fn=eval_fn, eval_every=cfg.eval_every)
        stage1_seconds = 0.0
        if method == "two_stage_dot":
            timed: dict = {}
            model, targets, generator = two_stage_start(
                "two_stream",
                form,
                x_states,
                x_goals,
                q_star,
                train,
                cfg.rank,
                cfg.hidden,
                seed,
                mdp.n_actions,
                rank_param=f"{section}.rank",
                timings=timed,
            )
            stage1_seconds = timed["stage1_seconds"]
            curve = train_two_stage(
                model, x_states, targets.phi, x_goals[train], targets.psi, cfg.steps, generator=generator, **common
            )
        else:
            generator = torch.Generator().manual_seed(seed)
            arch = "concat" if method == "e2e_concat" else "two_stream"
            model = build_uvfa(
                arch,
                form,
                None if arch == "concat" else "dot",
                x_states.shape[1],
                x_goals.shape[1],
                mdp.n_actions,
                cfg.rank,
                cfg.hidden,
                generator=generator,
            )
            data = data_from_table(values_of_form(q_star[train], form), x_states, x_goals[train])
            curve = train_e2e(model, data, cfg.steps, generator=generator, **common)
        floors = split_floors(q_star, mdp, splits, train, form, cfg.tau)
        counts = {"n_train_goals": len(train), "n_test_goals": len(test)} if cfg.goal_counts else {}
        stage1 = {"factorise_seconds": stage1_seconds} if cfg.timed_stage1 else {}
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
                    **{n: float(curve.metrics[n][i]) for n in cfg.metrics},
                    **counts,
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
                    **stage1,
                }
            )
    return rows, timings


def timings_table(out: Path, cell_files) -> pd.DataFrame:
    """The cells' timing rows, sorted by method, form, seed and step, written to ``out``/timings.csv."""
    timings = read_csvs(cell_files("_timings"))
    order = [c for c in ("method", "form", "seed", "step") if c in timings.columns]
    timings = timings.sort_values(order, kind="stable")
    write_csv(out / "timings.csv", timings)
    return timings


def fig3_report(out: Path, results: pd.DataFrame, cell_files) -> None:
    """Fig. 3 on four-rooms: timings.csv and the learning curves against updates and seconds."""
    four_rooms_plots.learning_curves(out / "fig3_learning_curves.png", results, timings_table(out, cell_files))


def lava_fig3_report(out: Path, results: pd.DataFrame, cell_files) -> None:
    """Fig. 3 on LavaWorld: timings.csv and the learning curves, drawn like the paper's panel."""
    lava_plots.fig3(out / "fig3_learning_curves.png", results, timings_table(out, cell_files))


def fig3_cell_result(cfg: Fig3Config | LavaFig3Config, method: str) -> CellResult:
    """:func:`fig3_cell` as a cell: its rows, and its timings as the ``timings`` extra output."""
    rows, timings = fig3_cell(cfg, method)
    return CellResult(rows, {"timings": pd.DataFrame(timings)})


#: the sweeps of this protocol (uvfa.experiments.registry lists them)
FIG3 = Sweep(
    Fig3Config,
    "methods",
    str,
    fig3_cell_result,
    "method",
    "{}.csv",
    "fig3_learning_curves",
    ("method", "form", "seed", "step"),
    fig3_report,
    ("timings",),
)
LAVA_FIG3 = Sweep(
    LavaFig3Config,
    "methods",
    str,
    fig3_cell_result,
    "method",
    "{}.csv",
    "fig3_learning_curves/lavaworld",
    ("method", "form", "seed", "step"),
    lava_fig3_report,
    ("timings",),
)
