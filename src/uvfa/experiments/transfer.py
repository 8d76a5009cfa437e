"""Transfer to unseen goals (Fig. 12, cited from section 4.2): one protocol, learned two ways.

Per seed, a UVFA is pre-trained on the training goals; an exact copy of its state dict is the start of 'transfer',
trained further on the test goals, against 'scratch', the same architecture from the seed's initial weights trained
on the same test goals with the same draws; both are measured at the same points of :func:`fig12_schedule` (0 first)
on the test and the training goals (:func:`transfer_and_scratch`). Two sections run it:

- ``fig12_transfer`` (:class:`Fig12Config`, :func:`fig12_cell`), the paper's: supervised, pre-trained two-stage
  (section 3.1) and continued end to end on the test goals' ground truth; goals split by
  uvfa.core.goals.split_candidates with default_rng(seed) over ``World.goal_candidates(lava_goals)``; samples are
  updates x ``batch_size``, from 10 (10 ** 1) up.
- ``fig12_bootstrap`` (:class:`Fig12BootstrapConfig`, :func:`fig12_bootstrap_cell`): direct bootstrapping
  (Equation 1, section 5.3; uvfa.experiments.bootstrapping) for both phases, from a seeded history; goals split by
  uvfa.core.goals.split_goals with default_rng([seed, 12]) over the goals (the states where goals are states);
  samples are (transition, goal) pairs, updates x uvfa.experiments.bootstrapping.pairs_per_update, from 1 (10 ** 0)
  up.

Worlds. Both take any registered world by name, a named gym world whose goals are sets of states included (G goals
over S states; Q* (G, S, A), ``World.q_star``; the splits and scores are over goal indices). phi reads the states'
features (``features``; fig12_bootstrap: the observation); psi reads the same rows for its goals where goals are
states, and ``goal_set_features`` of the goal's cell where goals are sets of states (a goal has no one
observation; uvfa.experiments.common.goal_inputs). An architecture that shares phi's first layer with psi
(``partially_symmetric``) needs goals that are states and is refused on the other worlds (``arch``).

Seeds. For seed ``k``: model init ``torch.Generator().manual_seed(k)`` (pre-training and scratch alike); the
continuation's draws ``manual_seed(30_000 + k)``, the same for transfer and scratch. fig12_transfer's pre-training
goes on drawing from the generator that initialised its model; fig12_bootstrap's draws from ``manual_seed(20_000 +
k)``, its history from ``np.random.default_rng([k, 11])``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pandas as pd
import torch

from uvfa.core.errors import ConfigError
from uvfa.core.goals import split_candidates, split_goals
from uvfa.core.metrics import FORMS, held_out_scores, split_floors, split_scores, values_of_form
from uvfa.core.validate import (
    Config,
    Fields,
    SharedField,
    check_choice,
    check_int,
    check_nonempty,
    check_number,
    check_positive,
    check_positive_int,
    param,
)
from uvfa.envs.world import make_world
from uvfa.experiments.bootstrapping import BootFields, boot_config, build_model_for, history_for, pairs_per_update
from uvfa.experiments.common import (
    TWO_STREAM_ARCHS,
    WORLD_ORDER,
    CellResult,
    ExperimentFields,
    PointEvaluator,
    Sweep,
    WorldConfig,
    check_goal_set_arch,
    experiment_world,
    goal_inputs,
    q_table,
    row_params,
    two_stage_start,
)
from uvfa.learn.bootstrap import train_bootstrap
from uvfa.plots import bootstrap as bootstrap_plots

__all__ = [
    "FIG12",
    "FIG12_BOOTSTRAP",
    "fig12_report",
    "with_model",
    "Fig12BootstrapConfig",
    "Fig12Config",
    "fig12_bootstrap_cell",
    "fig12_cell",
    "fig12_schedule",
    "transfer_and_scratch",
]


#: the fields of both sections' continuation schedule (:func:`fig12_schedule`)
_pretrain_steps = SharedField(10000, check_positive_int, doc="updates of the pre-training on the training goals.")
_max_samples = SharedField(
    100000,
    check_positive_int,
    doc="samples of the continuation at the last measurement point (the paper's axis: 1e5).",
)
_points_per_decade = SharedField(
    2,
    check_positive_int,
    doc="log-spaced measurement points per decade of samples, up to ``max_samples``, and one at 0.",
)


@dataclass(frozen=True)
class Fig12Config(WorldConfig):
    """``fig12_transfer``: transfer to unseen goals (Fig. 12, cited from section 4.2), supervised.

    Per seed: a UVFA pre-trained two-stage (stage 1 the rank-n SVD of the training goals' matrix, stage 2 phi and
    psi regressed onto its factors, section 3.1) on a random half of the goals; then trained end to end on the
    test goals' ground truth from those weights ('transfer'), against the same architecture from its initial
    weights ('scratch', the caption's "training on the test set from scratch (end-to-end)"). The bootstrapping
    variant of the same protocol is ``fig12_bootstrap`` (uvfa.experiments.transfer). Any registered world (``env``);
    where its goals are sets of states psi reads ``goal_set_features`` and ``arch`` must be ``two_stream``.
    """

    section: ClassVar[str] = "fig12_transfer"

    seeds: tuple = ExperimentFields.seed_sweep()
    env: str = ExperimentFields.world("three_rooms_7x7")
    layout_file: str = ExperimentFields.layout_file()
    gamma: float = Fields.gamma()
    form: str = param("V", check_choice, FORMS)
    """``V`` = V(s, g) (the paper's V(s, g; theta) of section 4), acted on through the world's deterministic model
    (one-step lookahead, uvfa.core.metrics.q_of_form); ``Q`` = Q(s, a, g), phi has A heads."""
    arch: str = param("partially_symmetric", check_choice, TWO_STREAM_ARCHS)
    """``partially_symmetric`` (phi and psi share their first layer, section 3: what carries state knowledge over
    to unseen goals, Fig. 7) or ``two_stream`` (separate MLPs)."""
    features: str = ExperimentFields.same_features()
    goal_set_features: str = ExperimentFields.goal_set_features()
    lava_goals: bool = ExperimentFields.lava_goals()
    train_goal_fraction: float = Fields.train_goal_fraction()
    rank: int = Fields.rank(15, suffix=" (the paper: 15)")
    pretrain_steps: int = _pretrain_steps(suffix=" (stage-2 regression updates)")
    max_samples: int = _max_samples(suffix=": test-goal (s, g) entries drawn, ``batch_size`` per update")
    points_per_decade: int = _points_per_decade(suffix="; the first at 10 samples")
    lr: float = Fields.lr(suffix=" of the pre-training and of scratch's training")
    transfer_lr: float = param(0.0005, check_positive)
    """Adam learning rate of the transfer's continuation from the pre-trained weights (the paper does not say; a
    fine-tuning rate, as Fig. 8's third stage: at ``lr`` the first updates undo much of what pre-training gave the
    test goals)."""
    batch_size: int = Fields.batch_size()
    hidden: int = Fields.hidden()
    tau: float = Fields.tau()

    def check_together(self) -> None:
        super().check_together()
        check_goal_set_arch(f"{self.section}.arch", self.arch, self.env)


@dataclass(frozen=True)
class Fig12BootstrapConfig(Config):
    """``fig12_bootstrap``: Fig. 12's protocol with direct bootstrapping (section 5.3) in place of the paper's supervised
    training (that one is ``fig12_transfer``, uvfa.experiments.transfer): 3-room 7x7 LavaWorld, rank 15. A UVFA is
    trained by direct bootstrapping on the
    training goals (``pretrain_steps`` updates), then trained further on the test goals ('transfer', from the
    pre-trained weights), against the same architecture and initial weights trained on the test goals from scratch
    ('scratch'); policy quality and MSE on the test goals against the added samples: (transition, goal) pairs of the
    continuation, ``steps * batch_size * max(goal_batch, 1)`` (capped at the number of test goals), measured at 0 and
    at log-spaced points up to ``max_samples`` (:func:`fig12_schedule`). Any world its name alone builds (``layout``);
    where its goals are sets of states psi reads ``goal_set_features`` and ``arch`` must not be
    ``partially_symmetric``.
    """

    section: ClassVar[str] = "fig12_bootstrap"

    seeds: tuple = ExperimentFields.seed_sweep((0, 1, 2, 3, 4), check_nonempty, "seed", check_int, low=0)
    layout: str = ExperimentFields.named_world("three_rooms_7x7")
    goal_set_features: str = ExperimentFields.goal_set_features()
    gamma: float = BootFields.gamma()
    train_goal_fraction: float = Fields.train_goal_fraction(
        0.5, check_number, 0.0, 1.0, suffix=" (section 4.2: a random half)"
    )
    arch: str = BootFields.arch()
    h: str = BootFields.h()
    rank: int = BootFields.rank(15)
    hidden: int = BootFields.hidden()
    pretrain_steps: int = _pretrain_steps(10000, check_int)
    max_samples: int = _max_samples(100000, check_int, suffix=": (transition, goal) pairs")
    points_per_decade: int = _points_per_decade(2, check_int, suffix="; the first at 1 sample")
    batch_size: int = BootFields.batch_size()
    goal_batch: int = BootFields.goal_batch()
    lr: float = BootFields.lr()
    target_update_every: int = BootFields.target_update_every()
    history_steps: int = BootFields.history_steps()
    episode_length: int = BootFields.episode_length()
    tau: float = BootFields.tau()

    def check_together(self) -> None:
        check_goal_set_arch(f"{self.section}.arch", self.arch, self.layout)


# --- the protocol ------------------------------------------------------------------------------------------------


def fig12_schedule(cfg, per_update: int, first_decade: int) -> np.ndarray:
    """The continuation's measurement points in updates (P,), 0 first: ceil(samples / ``per_update``) for samples at
    ``cfg.points_per_decade`` log-spaced points per decade from 10 ** ``first_decade`` up to ``cfg.max_samples``
    (max_samples itself last); samples = steps * per_update."""
    top = math.log10(cfg.max_samples)
    ppd = cfg.points_per_decade
    samples = 10 ** (np.arange(first_decade * ppd, math.floor(top * ppd) + 1) / ppd)
    steps = np.unique(np.ceil(np.append(samples, cfg.max_samples) / per_update).astype(np.int64))
    return np.concatenate([[0], steps[steps >= 1]])


def transfer_and_scratch(
    pretrain: Callable[[], Any], fresh: Callable[[], Any], continuation: Callable[[str, Any], list[dict]]
) -> tuple[list[dict], dict]:
    """Fig. 12's protocol: ``pretrain()`` returns the pre-trained UVFA, of which an exact state-dict copy is taken;
    then ``continuation(method, model)`` trains and measures (its rows) 'transfer', from a ``fresh()`` model (the
    seed's initial weights) with the copy loaded (strict), and 'scratch', from a ``fresh()`` model as it is.
    Returns the rows, transfer first, and the copy (the cell stage writes it beside the rows)."""
    pretrained = copy.deepcopy(pretrain().state_dict())
    rows = []
    for method in ("transfer", "scratch"):
        model = fresh()
        if method == "transfer":
            model.load_state_dict(copy.deepcopy(pretrained), strict=True)
        rows += continuation(method, model)
    return rows, pretrained


# --- fig12_transfer: supervised ----------------------------------------------------------------------------------


def fig12_cell(cfg: Fig12Config, seed: int) -> tuple[list[dict], dict]:
    """One seed of Fig. 12 (supervised, section 4.2): pre-train two-stage on the training goals, then 'transfer'
    (end-to-end on the test goals' ground truth, from an exact copy of the pre-trained weights) and 'scratch' (the
    same from the seed's initial weights, the same minibatches). Rows: params, seed, method, samples (updates x
    batch_size), steps, uvfa.core.metrics.split_scores on the test and the training goals (mse, mse_q,
    policy_quality) and the floors of both splits (split_floors: uniform, goal-blind psi, V's lookahead of 0).
    Returns the rows (transfer first) and the pre-trained state dict."""
    from uvfa.learn.training import data_from_table, train_e2e, train_two_stage
    from uvfa.models.architectures import build_uvfa

    section = "fig12_transfer"
    if int(seed) != seed or seed < 0:
        raise ConfigError(f"{section}.seeds: must be a list of integers >= 0, got {seed!r}")
    seed = int(seed)
    torch.set_num_threads(1)
    world = experiment_world(section, cfg.env, cfg.layout_file, cfg.gamma)
    mdp, q_star, x = world.mdp, world.q_star, world.features(cfg.features)
    x_goals = goal_inputs(world, x, cfg.goal_set_features)  # (G, F_g): x itself where goals are states
    train, test = split_candidates(
        world.goal_candidates(cfg.lava_goals), cfg.train_goal_fraction, seed, f"{section}.train_goal_fraction"
    )
    splits = {"test": test, "train": train}

    def pretrain():  # stage 1 (the SVD), then stage 2 drawing on from the generator that initialised the model
        model, targets, generator = two_stage_start(
            cfg.arch,
            cfg.form,
            x,
            x_goals,
            q_star,
            train,
            cfg.rank,
            cfg.hidden,
            seed,
            mdp.n_actions,
            arch_param=f"{section}.arch",
            rank_param=f"{section}.rank",
        )
        train_two_stage(
            model,
            x,
            targets.phi,
            x_goals[train],
            targets.psi,
            cfg.pretrain_steps,
            generator=generator,
            lr=cfg.lr,
            batch_size=cfg.batch_size,
            eval_every=cfg.pretrain_steps,
        )
        return model

    def fresh():  # the seed's initial weights, the same as the pre-training's
        dims = (x.shape[1], x_goals.shape[1], mdp.n_actions, cfg.rank, cfg.hidden)
        return build_uvfa(cfg.arch, cfg.form, "dot", *dims, generator=torch.Generator().manual_seed(seed))

    data = data_from_table(values_of_form(q_star, cfg.form)[test], x, x_goals[test])
    floors = split_floors(q_star, mdp, splits, train, cfg.form, cfg.tau)
    schedule = fig12_schedule(cfg, cfg.batch_size, 1)

    def measure(m) -> dict:
        return split_scores(q_table(m, x, x_goals), cfg.form, q_star, mdp, splits, cfg.tau, acted_mse=True)

    def continuation(method: str, model) -> list[dict]:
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
        return [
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
            for steps in schedule
        ]

    return transfer_and_scratch(pretrain, fresh, continuation)


# --- fig12_bootstrap: direct bootstrapping -----------------------------------------------------------------------


def fig12_bootstrap_cell(cfg: Fig12BootstrapConfig, seed: int) -> tuple[list[dict], dict]:
    """One seed of Fig. 12 by direct bootstrapping: pre-train on the training goals (``pretrain_steps`` updates),
    then 'transfer' (from an exact state-dict copy of the pre-trained UVFA) and 'scratch' on the test goals, measured
    at :func:`fig12_schedule`. Rows: params, seed, method, samples, steps, and the scores on the test goals
    (policy_quality_test, mse_test) and on the training goals (policy_quality_train, mse_train). Returns the rows,
    transfer first, and the pre-trained state dict."""
    section = "fig12_bootstrap"
    check_int(f"{section}.seeds", seed, low=0)
    torch.set_num_threads(1)
    world = make_world(cfg.layout, None, cfg.gamma)
    x, q_star, mdp = world.features("observation"), world.q_star, world.mdp
    x_goals = goal_inputs(world, x, cfg.goal_set_features)  # (G, F_g): x itself where goals are states
    train, test = split_goals(
        world.n_goals, cfg.train_goal_fraction, np.random.default_rng([seed, 12]), f"{section}.train_goal_fraction"
    )
    hist = history_for(world, cfg.history_steps, cfg.episode_length, seed)

    def fresh():
        return build_model_for(cfg, x.shape[1], mdp.n_actions, seed, n_goal_in=x_goals.shape[1])

    def pretrain():
        model = fresh()
        train_bootstrap(
            model,
            hist,
            x,
            x_goals[train],
            train,
            boot_config(cfg, cfg.pretrain_steps),
            generator=torch.Generator().manual_seed(20_000 + seed),
            eval_every=cfg.pretrain_steps,
        )
        return model

    per_update = pairs_per_update(cfg, len(test))
    steps = fig12_schedule(cfg, per_update, 0)

    def evaluate(m) -> dict:
        out = {}
        for split, goals in (("test", test), ("train", train)):
            s = held_out_scores(q_table(m, x, x_goals[goals]), q_star[goals], mdp, goals, cfg.tau)
            out.update({f"policy_quality_{split}": s["policy_quality"], f"mse_{split}": s["mse"]})
        return out

    def continuation(method: str, model) -> list[dict]:
        points = [(0, evaluate(model))]
        curve = train_bootstrap(
            model,
            hist,
            x,
            x_goals[test],
            test,
            boot_config(cfg, int(steps[-1])),
            generator=torch.Generator().manual_seed(30_000 + seed),  # the same draws for both methods
            eval_fn=evaluate,
            eval_at=steps[1:],
        )
        names = list(points[0][1])
        points += [(int(st), {n: float(curve.metrics[n][i]) for n in names}) for i, st in enumerate(curve.step)]
        base = {"experiment": section, **row_params(cfg), "seed": int(seed), "method": method}
        return [{**base, "samples": st * per_update, "steps": st, **vals} for st, vals in points]

    return transfer_and_scratch(pretrain, fresh, continuation)


def fig12_report(out: Path, results: pd.DataFrame, cell_files) -> None:
    """Fig. 12: the test goals' policy quality and MSE against the added samples, transfer beside scratch (the file
    is named after the folder: fig12_transfer.png, fig12_bootstrap.png)."""
    bootstrap_plots.fig12(out / f"{out.name}.png", results.to_dict("records"))


def with_model(fn: Callable[[Any, int], tuple[list[dict], dict]]) -> Callable[[Any, int], CellResult]:
    """A Fig. 12 cell, fn(cfg, seed) -> (rows, the pre-trained state dict), with the state dict as the ``model``
    extra output (the UVFA transfer starts from)."""

    def run(cfg, seed: int) -> CellResult:
        rows, saved = fn(cfg, seed)
        return CellResult(rows, {"model": saved})

    return run


#: the sweeps of this protocol (uvfa.experiments.registry lists them)
FIG12 = Sweep(
    Fig12Config,
    "seeds",
    int,
    with_model(fig12_cell),
    "seed",
    "seed_{}.csv",
    "fig12_transfer",
    WORLD_ORDER,
    fig12_report,
    ("model",),
)
FIG12_BOOTSTRAP = Sweep(
    Fig12BootstrapConfig,
    "seeds",
    int,
    with_model(fig12_bootstrap_cell),
    "seed",
    "seed_{}.csv",
    "fig12_bootstrap",
    WORLD_ORDER,
    fig12_report,
    ("model",),
)
