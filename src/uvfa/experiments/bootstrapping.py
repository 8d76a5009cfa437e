"""Direct bootstrapping (Equation 1, section 5.3; Fig. 11), and what the other bootstrapping protocols share.

Fig. 11 (``fig11_bootstrap``, :func:`fig11_cell`): a UVFA learned straight from a seeded random-walk history by the
Q-learning variant of Equation 1 (uvfa.learn.bootstrap.train_bootstrap) on every goal of the world (G = S where goals
are states), with a seeded fraction of the (s, g) pairs never updated; policy quality and MSE against Q* on the
held-out pairs and on the rest (uvfa.core.metrics.held_out_scores). The world is the registry's
(uvfa.envs.world.make_world), Q* its ``World.q_star``; states and goals are the flattened pixel observations
(``World.features("observation")``, section 4.2: the learner sees observations only, never the state index).

Any world its name alone builds, gym worlds included. Where goals are sets of states (``minigrid_empty_5x5``: a goal
is the agent's cell whatever its heading) phi reads the env's own observation and psi the goal's
``goal_set_features`` (uvfa.experiments.common.goal_inputs: a goal has no one observation), the history carries each
s_{t+1}'s achieved goal for the pseudo-reward (:func:`history_for`), and the models that share phi with psi
(``ds_shared``, ``da_shared``; ``literal`` with arch ``partially_symmetric``) are refused by the config
(:func:`check_goal_set_models`).

Shared with the transfer (uvfa.experiments.transfer, ``fig12_bootstrap``) and reachability
(uvfa.experiments.reachability, supplement D) protocols: :func:`boot_config` (a section's learner fields ->
uvfa.learn.bootstrap.BootstrapConfig), :func:`build_model_for` (the literal Q-form UVFA of ``arch`` and ``h``),
:func:`history_for` (the seeded history) and :func:`pairs_per_update`.

Seeds. For seed ``k``: history ``np.random.default_rng([k, 11])``; model init ``torch.Generator().manual_seed(k)``;
held-out mask ``manual_seed(10_000 + k)``; training draws ``manual_seed(20_000 + k)``.

Threads: each cell sets torch.set_num_threads(1): with minibatches of 20 on 128-wide MLPs a second thread slows
training down, badly so on a shared machine.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pandas as pd
import torch

from uvfa.core.errors import ConfigError
from uvfa.core.metrics import held_out_scores
from uvfa.core.validate import (
    REQUIRED,
    Config,
    Fields,
    SharedField,
    check_choice,
    check_flag,
    check_int,
    check_nonempty,
    check_number,
    param,
)
from uvfa.data.experience import History, random_walk, with_goals
from uvfa.envs.world import STATE_GOAL_NAMES, World, make_world
from uvfa.experiments.common import (
    WORLD_ORDER,
    ExperimentFields,
    Sweep,
    check_goal_set_arch,
    goal_inputs,
    model_q,
    row_params,
    rows_only,
)
from uvfa.learn.bootstrap import BootstrapConfig, DivergenceError, held_out_pairs, train_bootstrap
from uvfa.models.reachability import MODELS as REACHABILITY_MODELS
from uvfa.plots import bootstrap as bootstrap_plots

__all__ = [
    "FIG11",
    "fig11_report",
    "ARCHS",
    "BootFields",
    "FIG11_MODELS",
    "HS",
    "Fig11Config",
    "boot_config",
    "build_model_for",
    "check_goal_set_models",
    "fig11_cell",
    "fig11_model",
    "history_for",
    "pairs_per_update",
]

ARCHS = ("two_stream", "partially_symmetric", "concat")
#: Fig. 11's models: the paper's literal Q-form UVFA, or one of supplement D's reachability models.
FIG11_MODELS = ("literal", *REACHABILITY_MODELS)
HS = ("distance", "dot")


class BootFields:
    """The fields the bootstrapping sections share (``fig11_bootstrap``, ``fig12_bootstrap``, ``figD_embeddings``),
    each a uvfa.core.validate.SharedField called in place (``rank: int = BootFields.rank()``). Their checks are the
    strict ones these sections have always had: an integer must be an int (check_int), a rate a finite number in
    range (check_number), where the supervised sections' fields take any number in range."""

    seeds = ExperimentFields.seeds.variant(REQUIRED, check_int)
    gamma = Fields.gamma.variant(0.9, check_number, 0.0, 1.0, suffix="; also the base of h = gamma ** distance")
    arch = SharedField(
        "two_stream",
        check_choice,
        ARCHS,
        doc="UVFA architecture: ``two_stream`` | ``partially_symmetric`` | ``concat``.",
    )
    h = SharedField("distance", check_choice, HS, doc="``distance`` (h = gamma ** ||phi(s, a) - psi(g)||_2) | ``dot``.")
    rank = Fields.rank.variant(7, check_int)
    hidden = Fields.hidden.variant(128, check_int)
    batch_size = Fields.transition_batch_size.variant(20, check_int)
    goal_batch = Fields.goal_batch
    lr = Fields.lr.variant(0.005, check_number, 0.0, math.inf)
    target_update_every = Fields.target_update_every
    history_steps = SharedField(
        100000,
        check_int,
        doc="transitions of the seeded random-walk history (Algorithm 1, lines 2-5) that the updates draw from.",
    )
    episode_length = Fields.episode_length.variant(100, check_int)
    tau = Fields.tau.variant(0.05, check_number, 0.0, math.inf)


@dataclass(frozen=True)
class Fig11Config(Config):
    """``fig11_bootstrap``: direct bootstrapping (Equation 1) on the 2-room 10x10 LavaWorld, G = S, policy quality
    against the fraction of (s, g) pairs held out (Fig. 11). Any world its name alone builds (``layout``); where its
    goals are sets of states, psi reads ``goal_set_features`` and the config refuses the models sharing phi with psi
    (:func:`check_goal_set_models`).
    """

    section: ClassVar[str] = "fig11_bootstrap"

    held_out_fractions: tuple = param(
        (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9),
        check_nonempty,
        "fraction",
        check_number,
        0.0,
        1.0,
        low_open=False,
    )
    """the sweep: fractions of the (s, g) pairs never updated, each in [0, 1); one DVC cell each."""
    seeds: int = BootFields.seeds(5)
    layout: str = ExperimentFields.named_world("two_rooms_10x10")
    goal_set_features: str = ExperimentFields.goal_set_features()
    gamma: float = BootFields.gamma()
    models: tuple = param(("da_shared", "literal"), check_nonempty, "model", check_choice, FIG11_MODELS)
    """the models every cell trains (a ``model`` column): ``literal``, the paper's Q(s, a, g) UVFA of ``arch`` and
    ``h`` trained by Equation 1 (section 5.3), kept as the ablation; or a supplement D model
    (uvfa.models.reachability.MODELS), e.g. ``da_shared``: V(s, g) = gamma ** D_A with phi = psi_2, so every state
    is its own goal at distance 0, acting through the world's model, Q(s, a, g) = V(T_a(s), g), and trained by
    V-only bootstrapping with that model (held-out pairs masked as (s_{t+1}, g)). ``arch`` and ``h`` apply to
    ``literal`` only. Where goals are sets of states, the shared models (phi = psi) cannot read a goal's inputs: the
    config refuses them."""
    arch: str = BootFields.arch()
    h: str = BootFields.h()
    rank: int = BootFields.rank()
    hidden: int = BootFields.hidden()
    steps: int = param(10000, check_int)
    """updates (the paper: 10^4)."""
    batch_size: int = BootFields.batch_size()
    goal_batch: int = BootFields.goal_batch()
    lr: float = BootFields.lr()
    target_update_every: int = BootFields.target_update_every()
    history_steps: int = BootFields.history_steps()
    episode_length: int = BootFields.episode_length()
    tau: float = BootFields.tau()
    compiled: bool = param(False, check_flag)
    """the ``literal`` model's updates by the compiled kernel (uvfa.learn.kernels.bootstrap_updates, the same rule as
    autograd to float rounding, about half its time here); it covers arch ``two_stream`` with goal_batch >= 1 and
    target_update_every 0. The reachability models always run autograd."""

    def check_together(self) -> None:
        check_goal_set_models(self)


# --- what the bootstrapping protocols share ----------------------------------------------------------------------


def boot_config(cfg, steps: int) -> BootstrapConfig:
    """The learner's settings (uvfa.learn.bootstrap.BootstrapConfig) of a section ``cfg``, for ``steps`` updates:
    every learner field the section has, by name (``BootstrapConfig.from_config``: batch_size, lr,
    target_update_every, goal_batch, and figD's lr_decay_from and lr_final), the others the learner's defaults, and
    ``compiled`` false: Fig. 11's ``compiled`` means its literal model only, which :func:`fig11_cell` compiles."""
    return BootstrapConfig.from_config(cfg, steps=steps, compiled=False)


def build_model_for(cfg, n_in: int, n_actions: int, seed: int, n_goal_in: int | None = None):
    """The literal Q-form UVFA of section 5.3 for a section ``cfg`` (``arch``, ``h``, ``rank``, ``hidden``,
    ``gamma``): states with ``n_in`` inputs, goals with ``n_goal_in`` (None: ``n_in``, goals are states),
    initialised from torch seed ``seed``."""
    from uvfa.models.architectures import build_uvfa

    h = None if cfg.arch == "concat" else cfg.h
    return build_uvfa(
        cfg.arch,
        "Q",
        h,
        n_in,
        n_in if n_goal_in is None else n_goal_in,
        n_actions,
        cfg.rank,
        cfg.hidden,
        gamma=cfg.gamma,
        generator=torch.Generator().manual_seed(seed),
    )


def history_for(world: World, steps: int, episode_length: int, seed: int) -> History:
    """The seeded random-walk history of ``world`` (Algorithm 1, lines 2-5), drawn from default_rng([seed, 11]), with
    each s_{t+1}'s achieved goal (uvfa.data.experience.with_goals: the pseudo-reward of section 4 where goals are sets
    of states; the history as drawn where goals are states)."""
    history = random_walk(world.mdp, world, steps, episode_length, np.random.default_rng([seed, 11]))
    return with_goals(history, world.mdp.achieved)


def pairs_per_update(cfg, n_goals: int) -> int:
    """(transition, goal) pairs per update of a section ``cfg`` over ``n_goals`` goals: ``batch_size`` times
    ``min(goal_batch, n_goals)``, or times 1 with goal_batch 0 (one random goal per transition)."""
    return cfg.batch_size * (min(cfg.goal_batch, n_goals) if cfg.goal_batch else 1)


# --- Fig. 11 -----------------------------------------------------------------------------------------------------


def fig11_model(cfg: Fig11Config, name: str, n_in: int, n_actions: int, seed: int, n_goal_in: int | None = None):
    """The seed's initial UVFA of model ``name`` (:data:`FIG11_MODELS`): states with ``n_in`` inputs, goals with
    ``n_goal_in`` (None: ``n_in``, as a shared model needs; uvfa.models.reachability.build_model)."""
    from uvfa.models.reachability import build_model

    if name == "literal":
        return build_model_for(cfg, n_in, n_actions, seed, n_goal_in)
    generator = torch.Generator().manual_seed(seed)
    return build_model(name, n_in, n_actions, cfg.rank, cfg.hidden, cfg.gamma, generator, n_goal_in)


def check_goal_set_models(cfg: Fig11Config) -> None:
    """Where the goals of ``cfg.layout`` are sets of states (not in uvfa.envs.world.STATE_GOAL_NAMES), psi reads other
    inputs than phi (``goal_set_features``): a ConfigError for the models that share phi with psi (supplement D's
    ``*_shared``, phi = psi; ``literal`` with a :data:`uvfa.experiments.common.SHARING_ARCHS` arch, section 3)."""
    if cfg.layout in STATE_GOAL_NAMES:
        return
    shared = [m for m in cfg.models if m != "literal" and REACHABILITY_MODELS[m][2]]
    if shared:
        raise ConfigError(
            f"fig11_bootstrap.models: {', '.join(shared)} share phi with psi (phi = psi, supplement D), so goals need "
            f"the states' inputs; {cfg.layout}'s goals are sets of states: use literal or the unshared models"
        )
    if "literal" in cfg.models:  # the arch is the literal model's
        check_goal_set_arch("fig11_bootstrap.arch", cfg.arch, cfg.layout)


def fig11_cell(cfg: Fig11Config, fraction: float) -> list[dict]:
    """One held-out fraction, every seed: train for ``cfg.steps`` updates on every goal (G,; goal indices) with the
    (s, g) pairs of uvfa.learn.bootstrap.held_out_pairs (an (S, G) mask) never updated, then score (Q (G, S, A)
    against World.q_star). One row per seed: params,
    ``model``, ``held_out_fraction``, ``seed``, policy_quality / mse (all pairs), ``*_held_out`` and
    ``*_trained`` (see uvfa.core.metrics.held_out_scores), ``final_loss`` and ``diverged_at`` (0 = did not diverge;
    a diverged run has NaN scores)."""
    check_number("fig11_bootstrap.held_out_fractions", fraction, 0.0, 1.0, low_open=False)
    torch.set_num_threads(1)  # small MLPs, minibatch 20: extra threads cost more than they give
    world = make_world(cfg.layout, None, cfg.gamma)
    x, q_star, mdp = world.features("observation"), world.q_star, world.mdp
    x_goals = goal_inputs(world, x, cfg.goal_set_features)  # (G, F_g): x itself where goals are states
    goals = np.arange(world.n_goals)
    rows = []
    for name, seed in itertools.product(cfg.models, range(cfg.seeds)):  # every model sees the same pairs per seed
        hist = history_for(world, cfg.history_steps, cfg.episode_length, seed)
        held = held_out_pairs(
            world.n_states, world.n_goals, float(fraction), torch.Generator().manual_seed(10_000 + seed)
        )
        model = fig11_model(cfg, name, x.shape[1], mdp.n_actions, seed, x_goals.shape[1])
        boot = boot_config(cfg, cfg.steps)
        if cfg.compiled and name == "literal":
            if cfg.arch != "two_stream" or cfg.goal_batch < 1 or cfg.target_update_every != 0:
                raise ConfigError(
                    "fig11_bootstrap.compiled: true needs arch two_stream, goal_batch >= 1 and target_update_every 0 "
                    f"(got {cfg.arch}, {cfg.goal_batch}, {cfg.target_update_every}); set compiled: false"
                )
            boot = dataclasses.replace(boot, compiled=True)
        base = {
            "experiment": "fig11_bootstrap",
            **row_params(cfg),
            "model": name,
            "held_out_fraction": float(fraction),
            "seed": seed,
        }
        try:
            curve = train_bootstrap(
                model,
                hist,
                x,
                x_goals,
                goals,
                boot,
                generator=torch.Generator().manual_seed(20_000 + seed),
                held_out=held,
                eval_every=cfg.steps,
                next_state_table=mdp.next_state if model.form == "V" else None,
            )
        except DivergenceError as err:
            nan = {
                k: math.nan
                for k in (
                    "policy_quality",
                    "mse",
                    "policy_quality_held_out",
                    "mse_held_out",
                    "policy_quality_trained",
                    "mse_trained",
                )
            }
            rows.append({**base, **nan, "final_loss": math.nan, "diverged_at": int(err.step)})
            continue
        q_hat = model_q(model, x, x_goals, mdp)  # (G, S, A); a V model through T
        rows.append(
            {
                **base,
                **held_out_scores(q_hat, q_star, mdp, goals, cfg.tau, held.numpy()),
                "final_loss": float(curve.loss[-1]),
                "diverged_at": 0,
            }
        )
    return rows


def fig11_report(out: Path, results: pd.DataFrame, cell_files) -> None:
    """Fig. 11: policy quality and MSE (all, held-out and trained pairs) against the fraction held out."""
    bootstrap_plots.fig11(out / "fig11_bootstrap.png", results.to_dict("records"))


#: the sweep of this protocol (uvfa.experiments.registry lists it)
FIG11 = Sweep(
    Fig11Config,
    "held_out_fractions",
    float,
    rows_only(fig11_cell),
    "held_out_fraction",
    "fraction_{}.csv",
    "fig11_bootstrap",
    WORLD_ORDER,
    fig11_report,
)
