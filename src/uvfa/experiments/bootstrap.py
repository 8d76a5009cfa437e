"""Direct-bootstrapping experiments (section 5.3, Figs. 11 and 12, supplement D), one function per sweep cell.

Each cell builds its :class:`uvfa.envs.world.World` from the built-in layouts (:func:`lava_problem`,
:func:`grid_problem`), draws its own behaviour history with
uvfa.data.experience.random_walk (seeded), computes Q* with uvfa.core.truth.value_iteration and trains with
uvfa.learn.bootstrap.train_bootstrap (Equation 1). Rows are plain dicts of the params that made them and
the measured numbers; no timings, so equal configs give equal rows.

Inputs. LavaWorld: states and goals are the flattened pixel observations (H * W * 4, section 4.2):
the learner sees observations only, never the state index. Gridworlds (supplement D's 8x8
four-rooms and open grid): one-hot cells (``grid_features``; 'coords' possible), the same for goals; both
are ``World.features``.
Goals are states (G = S in figD and fig11; a split of S in fig12).

Seeds. For seed ``k``: history ``np.random.default_rng([k, 11])``; model init
``torch.Generator().manual_seed(k)``; held-out mask / goal split ``manual_seed(10_000 + k)`` /
``default_rng([k, 12])``; training draws ``manual_seed(20_000 + k)`` (fig12's continuation:
``30_000 + k``, the same for transfer and scratch).

Sweeps (tuple fields; one DVC cell per value): fig11 ``held_out_fractions``; fig12 ``seeds``;
figD ``runs``, "env/model" strings (env in :data:`FIGD_ENVS`, model in uvfa.models.reachability.MODELS).

Threads: each cell sets torch.set_num_threads(1) (as uvfa.experiments.four_rooms does): with minibatches of 20
on 128-wide MLPs a second thread slows training down, badly so on a shared machine.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import math
import re
from dataclasses import asdict, dataclass
from typing import ClassVar

import numpy as np
import torch

from uvfa.core.errors import ConfigError
from uvfa.core.mdp import TabularMDP
from uvfa.core.policy import policy_values, quality_of_values
from uvfa.core.validate import Config, check_choice, check_flag, check_int, check_nonempty, check_number, param
from uvfa.data.experience import History, random_walk
from uvfa.envs.lavaworld import LAVA_LAYOUTS, LAYOUT_DIR
from uvfa.envs.world import World, make_world, world_from_text
from uvfa.experiments.four_rooms import check_named_env, goal_candidates
from uvfa.learn.bootstrap import BootstrapConfig, DivergenceError, held_out_pairs, train_bootstrap
from uvfa.models.reachability import MODELS as REACHABILITY_MODELS

#: Supplement D's 8 x 8 four-rooms (the supplement does not draw it; ours): an 8 x 8 grid, outer
#: wall not drawn, a wall cross at row 4 and column 4 (rooms 4x4, 4x3, 3x4, 3x3), one doorway in
#: each of the four wall segments; 53 free cells.
FOUR_ROOMS_8X8 = "    w   \n    w   \n        \n    w   \nw wwww w\n    w   \n        \n    w   \n"

#: An open 8 x 8 grid (64 cells), for the 2-D projection of the learned embeddings.
OPEN_GRID_8X8 = "\n".join(["        "] * 8) + "\n"

#: Supplement D's 2-room 10x10 LavaWorld with doors that lead both ways alike (ours; the paper gives neither its
#: doors nor its entry cells): ``two_rooms_10x10`` with each room's entry cell moved beside its own door, room 0's
#: from (0, 0) to (8, 9) and room 1's from (0, 9) to (9, 1) (:func:`entries_moved`). Going through a door and
#: straight back costs two steps, so the steps from s to g equal those from g to s, where ``two_rooms_10x10``'s doors
#: lead to the far corner of the next room (steps 4.35 apart on average over goal pairs: scripts/figd_ceiling.py).
LAVA_2X10_PORTAL_ENTRIES = ((8, 9), (9, 1))

#: figD environments: name -> (kind, layout): a gridworld's text, a built-in LavaWorld's name, or a built-in
#: LavaWorld's name with each room's entry cell moved.
FIGD_ENVS = {
    "four_rooms_8x8": ("grid", FOUR_ROOMS_8X8),
    "lava_2x10": ("lava", "two_rooms_10x10"),
    "lava_2x10_portal": ("lava_entries", ("two_rooms_10x10", LAVA_2X10_PORTAL_ENTRIES)),
    "open_grid_8x8": ("grid", OPEN_GRID_8X8),
}

ARCHS = ("two_stream", "partially_symmetric", "concat")
#: Fig. 11's models: the paper's literal Q-form UVFA, or one of supplement D's reachability models.
FIG11_MODELS = ("literal", *REACHABILITY_MODELS)
HS = ("distance", "dot")
GRID_FEATURES = ("onehot", "coords")
#: figD_embeddings.inputs: the networks' inputs as they are, or standardised per feature over the states.
FIGD_INPUTS = ("raw", "standardised")


def check_run(param: str, run: str) -> None:
    """One figD run, 'env-model' (or 'env/model'), as :func:`parse_run` reads it."""
    parse_run(run, param=param)


def row_params(cfg) -> dict:
    """The scalar params of a config (sweep tuples left out: each row carries its own sweep value)."""
    return {k: v for k, v in asdict(cfg).items() if not isinstance(v, tuple)}


# ------------------------------------------------------------------------------------------
# Configs
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Fig11Config(Config):
    """``fig11_bootstrap``: direct bootstrapping (Equation 1) on the 2-room 10x10 LavaWorld, G = S, policy quality
    against the fraction of (s, g) pairs held out (Fig. 11).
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
    seeds: int = param(5, check_int)
    """seeds 0..seeds-1 in every cell."""
    layout: str = param("two_rooms_10x10", check_named_env)
    """the world by name, one whose goals are states (psi reads the goal's observation): a built-in LavaWorld
    (``one_room_7x7`` | ``two_rooms_7x7`` | ``three_rooms_7x7`` | ``two_rooms_10x10``, the paper's) or ``four_rooms``."""
    gamma: float = param(0.9, check_number, 0.0, 1.0)
    """external discount gamma_ext, in (0, 1); also the base of h = gamma ** distance."""
    models: tuple = param(("da_shared", "literal"), check_nonempty, "model", check_choice, FIG11_MODELS)
    """the models every cell trains (a ``model`` column): ``literal``, the paper's Q(s, a, g) UVFA of ``arch`` and
    ``h`` trained by Equation 1 (section 5.3), kept as the ablation; or a supplement D model
    (uvfa.models.reachability.MODELS), e.g. ``da_shared``: V(s, g) = gamma ** D_A with phi = psi_2, so every state
    is its own goal at distance 0, acting through the world's model, Q(s, a, g) = V(T_a(s), g), and trained by
    V-only bootstrapping with that model (held-out pairs masked as (s_{t+1}, g)). ``arch`` and ``h`` apply to
    ``literal`` only."""
    arch: str = param("two_stream", check_choice, ARCHS)
    """UVFA architecture: ``two_stream`` | ``partially_symmetric`` | ``concat``."""
    h: str = param("distance", check_choice, HS)
    """``distance`` (h = gamma ** ||phi(s, a) - psi(g)||_2) | ``dot``."""
    rank: int = param(7, check_int)
    """n, the embedding dimension."""
    hidden: int = param(128, check_int)
    """width of the two hidden ReLU layers of the MLPs."""
    steps: int = param(10000, check_int)
    """updates (the paper: 10^4)."""
    batch_size: int = param(20, check_int)
    """transitions per update."""
    goal_batch: int = param(0, check_int, 0)
    """goals per transition and update: 0 = one random goal per transition, k = k random goals shared by the batch,
    >= G = all goals (see uvfa.learn.bootstrap.BootstrapConfig)."""
    lr: float = param(0.005, check_number, 0.0, math.inf)
    """Adam learning rate."""
    target_update_every: int = param(0, check_int, 0)
    """0 = bootstrap on the current model; k = targets from a copy refreshed every k updates."""
    history_steps: int = param(100000, check_int)
    """transitions of the seeded random-walk history (Algorithm 1, lines 2-5) that the updates draw from."""
    episode_length: int = param(100, check_int)
    """steps per episode of the random-walk history."""
    tau: float = param(0.05, check_number, 0.0, math.inf)
    """policy-quality temperature."""
    compiled: bool = param(False, check_flag)
    """the ``literal`` model's updates by the compiled kernel (uvfa.learn.kernels.bootstrap_updates, the same rule as
    autograd to float rounding, about half its time here); it covers arch ``two_stream`` with goal_batch >= 1 and
    target_update_every 0. The reachability models always run autograd."""


@dataclass(frozen=True)
class Fig12BootstrapConfig(Config):
    """``fig12_bootstrap``: Fig. 12's protocol with direct bootstrapping (section 5.3) in place of the paper's supervised
    training (that one is ``fig12_transfer``, uvfa.experiments.lavaworld): 3-room 7x7 LavaWorld, rank 15. A UVFA is
    trained by direct bootstrapping on the
    training goals (``pretrain_steps`` updates), then trained further on the test goals ('transfer', from the
    pre-trained weights), against the same architecture and initial weights trained on the test goals from scratch
    ('scratch'); policy quality and MSE on the test goals against the added samples: (transition, goal) pairs of the
    continuation, ``steps * batch_size * max(goal_batch, 1)`` (capped at the number of test goals), measured at 0 and
    at log-spaced points up to ``max_samples`` (:func:`fig12_schedule`).
    """

    section: ClassVar[str] = "fig12_bootstrap"

    seeds: tuple = param((0, 1, 2, 3, 4), check_nonempty, "seed", check_int, low=0)
    """the sweep: one DVC cell per seed."""
    layout: str = param("three_rooms_7x7", check_named_env)
    """the world by name, one whose goals are states (psi reads the goal's observation): a built-in LavaWorld
    (``one_room_7x7`` | ``two_rooms_7x7`` | ``three_rooms_7x7``, the paper's | ``two_rooms_10x10``) or ``four_rooms``."""
    gamma: float = param(0.9, check_number, 0.0, 1.0)
    """external discount gamma_ext, in (0, 1); also the base of h = gamma ** distance."""
    train_goal_fraction: float = param(0.5, check_number, 0.0, 1.0)
    """fraction of the states drawn (per seed) as training goals, in (0, 1); the rest are test goals (section 4.2: a
    random half)."""
    arch: str = param("two_stream", check_choice, ARCHS)
    """UVFA architecture: ``two_stream`` | ``partially_symmetric`` | ``concat``."""
    h: str = param("distance", check_choice, HS)
    """``distance`` (h = gamma ** ||phi(s, a) - psi(g)||_2) | ``dot``."""
    rank: int = param(15, check_int)
    """n, the embedding dimension."""
    hidden: int = param(128, check_int)
    """width of the two hidden ReLU layers of the MLPs."""
    pretrain_steps: int = param(10000, check_int)
    """updates of the pre-training on the training goals."""
    max_samples: int = param(100000, check_int)
    """added samples (the continuation's (transition, goal) pairs) at the last point."""
    points_per_decade: int = param(2, check_int)
    """log-spaced measurement points per decade of added samples, up to max_samples."""
    batch_size: int = param(20, check_int)
    """transitions per update."""
    goal_batch: int = param(0, check_int, 0)
    """goals per transition and update: 0 = one random goal per transition, k = k random goals shared by the batch,
    >= G = all goals (see uvfa.learn.bootstrap.BootstrapConfig)."""
    lr: float = param(0.005, check_number, 0.0, math.inf)
    """Adam learning rate."""
    target_update_every: int = param(0, check_int, 0)
    """0 = bootstrap on the current model; k = targets from a copy refreshed every k updates."""
    history_steps: int = param(100000, check_int)
    """transitions of the seeded random-walk history (Algorithm 1, lines 2-5) that the updates draw from."""
    episode_length: int = param(100, check_int)
    """steps per episode of the random-walk history."""
    tau: float = param(0.05, check_number, 0.0, math.inf)
    """policy-quality temperature."""


@dataclass(frozen=True)
class FigDConfig(Config):
    """``figD_embeddings``: supplement D, goals are states (all of them, or all but lava: ``lava_goals``), h = gamma
    ** D; learning curves of policy quality.

    V models learn by V-only bootstrapping with the model T (uvfa.learn.bootstrap, supplement D), Q by Equation 1.
    """

    section: ClassVar[str] = "figD_embeddings"

    runs: tuple = param(
        (
            "four_rooms_8x8-ds_shared",
            "four_rooms_8x8-da_shared",
            "four_rooms_8x8-ds_unshared",
            "four_rooms_8x8-da_unshared",
            "four_rooms_8x8-q",
            "lava_2x10-ds_shared",
            "lava_2x10-da_shared",
            "lava_2x10-ds_unshared",
            "lava_2x10-da_unshared",
            "lava_2x10-q",
            "lava_2x10_portal-ds_shared",
            "lava_2x10_portal-da_shared",
            "open_grid_8x8-ds_shared",
        ),
        check_nonempty,
        "env/model run",
        check_run,
    )
    """the sweep, "env-model", one DVC cell each: env one of ``four_rooms_8x8`` (:data:`FOUR_ROOMS_8X8`),
    ``lava_2x10`` (the 2-room 10x10 LavaWorld, pixels), ``lava_2x10_portal`` (the same with each room's entry cell
    beside its own door, so that steps are symmetric: :data:`LAVA_2X10_PORTAL_ENTRIES`) or ``open_grid_8x8`` (for the
    embedding projection); model
    one of ``ds_shared`` (V, D_S, phi = psi) and ``da_shared`` (V, D_A, phi = psi_2), supplement D's main models;
    ``ds_unshared`` and ``da_unshared`` (separate phi and psi networks, the ablation); ``q`` (Q, D_S, phi(s, a))."""
    seeds: int = param(3, check_int)
    """seeds 0..seeds-1 in every cell."""
    gamma: float = param(0.9, check_number, 0.0, 1.0)
    """external discount gamma_ext, in (0, 1); also the base of h = gamma ** D."""
    rank: int = param(7, check_int)
    """n, the embedding dimension."""
    hidden: int = param(128, check_int)
    """width of the two hidden ReLU layers of the MLPs."""
    steps: int = param(10000, check_int)
    """updates per run."""
    eval_every: int = param(500, check_int)
    """updates per curve point."""
    batch_size: int = param(20, check_int)
    """transitions per update."""
    goal_batch: int = param(0, check_int, 0)
    """goals per transition and update: 0 = one random goal per transition, k = k random goals shared by the batch,
    >= G = all goals (see uvfa.learn.bootstrap.BootstrapConfig)."""
    lr: float = param(0.005, check_number, 0.0, math.inf)
    """Adam learning rate."""
    target_update_every: int = param(0, check_int, 0)
    """0 = bootstrap on the current model; k = targets from a copy refreshed every k updates."""
    history_steps: int = param(100000, check_int)
    """transitions of the seeded random-walk history (Algorithm 1, lines 2-5) that the updates draw from."""
    episode_length: int = param(100, check_int)
    """steps per episode of the random-walk history."""
    grid_features: str = param("onehot", check_choice, GRID_FEATURES)
    """inputs on the gridworlds: ``onehot`` | ``coords``."""
    inputs: str = param("standardised", check_choice, FIGD_INPUTS)
    """the networks' inputs: ``raw`` (the features as they are: LavaWorld's binary pixel channels, section 4.2) or
    ``standardised`` (each input feature shifted and scaled to mean 0 and variance 1 over the world's states, a
    constant feature set to 0; :func:`standardised`). The paper states no preprocessing. On the 2-room LavaWorld the
    two rooms' static pixels differ in about 80 inputs against about 2 for a move, and with raw inputs the rooms'
    embeddings fly apart (docs/results.md)."""
    lr_decay_from: float = param(0.5, check_number, 0.0, 1.0, False, False)
    """Adam's learning rate is ``lr`` for this fraction of the updates, then decays geometrically to
    ``lr * lr_final`` at the last (uvfa.learn.bootstrap.lr_at); 1 = constant. The paper states no schedule."""
    lr_final: float = param(0.1, check_number, 0.0, 1.0, True, False)
    """the learning rate at the last update as a fraction of ``lr``, in (0, 1]; 1 = constant."""
    lava_goals: bool = param(False, check_flag)
    """whether the lava cells of ``lava_2x10`` are goals (supplement D says G = S; the paper does not say whether a
    deadly cell is a goal); false: goals are the other states, trained on and scored (the lava cells stay states).
    A lava goal asks the agent to die on one cell, and an arrival value that is 0 on entering lava everywhere but at
    that one goal is what a distance cannot express (see docs/results.md)."""
    tau: float = param(0.05, check_number, 0.0, math.inf)
    """policy-quality temperature."""


EXPERIMENTS = {"fig11_bootstrap": Fig11Config, "fig12_bootstrap": Fig12BootstrapConfig, "figD_embeddings": FigDConfig}


def parse_run(run: str, param: str = "figD_embeddings.runs") -> tuple[str, str]:
    """'env-model' (or 'env/model') -> (env, model); a ConfigError naming ``param`` otherwise.

    The params use '-' so that each run names a DVC matrix cell (figD_embeddings_cell@env-model).
    """
    from uvfa.models.reachability import MODELS

    parts = run.replace("/", "-", 1).split("-") if isinstance(run, str) else []
    if len(parts) != 2 or parts[0] not in FIGD_ENVS or parts[1] not in MODELS:
        raise ConfigError(
            f"{param}: each run must be 'env/model' with env one of {', '.join(FIGD_ENVS)} and model "
            f"one of {', '.join(MODELS)}, got {run!r}"
        )
    return parts[0], parts[1]


# ------------------------------------------------------------------------------------------
# Environments, ground truth and scores
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Problem:
    """A World with what the cells compute from it once: ``x`` (S, F) float32, the inputs of states and goals
    (``world.features``, goals are states), and ``q_star`` (S, S, A), Q*_g(s, a) for every goal g = s."""

    world: World
    x: np.ndarray
    q_star: np.ndarray


def problem(world: World, features: str) -> Problem:
    """``world`` with ``world.features(features)`` as inputs and Q* of every goal (World.q_star)."""
    return Problem(world, world.features(features), world.q_star)


def lava_problem(name: str, gamma: float) -> Problem:
    """A built-in LavaWorld with flattened pixel observations (S, H * W * 4) as inputs."""
    return problem(make_world(name, None, gamma), "observation")


def grid_problem(name: str, text: str, gamma: float, features: str = "onehot") -> Problem:
    """A gridworld from layout text (``name`` in errors), cells as ``onehot`` or ``coords`` inputs."""
    return problem(world_from_text("gridworld", text, gamma, source=name), features)


def history_for(p: Problem, steps: int, episode_length: int, seed: int) -> History:
    """The seeded random-walk history (Algorithm 1, lines 2-5)."""
    return random_walk(p.world.mdp, p.world, steps, episode_length, np.random.default_rng([seed, 11]))


def q_table(model, x_states: np.ndarray, x_goals: np.ndarray) -> np.ndarray:
    """model.table as float64: (G, S, A) for a Q-form model, (G, S) for a V-form one (use
    :func:`model_q` for the Q a V model's policy acts on)."""
    with torch.no_grad():
        return model.table(torch.from_numpy(x_states), torch.from_numpy(x_goals)).double().numpy()


def q_from_afterstate(v: np.ndarray, mdp: TabularMDP) -> np.ndarray:
    """Q(s, a, g) = [gamma_ext(s) != 0] V(T_a(s), g) from the arrival value V (G, S): (G, S, A).

    Exact for the optimum: Q*_g(s, a) = R_g + gamma_g(s') V*_g(s') = W*_g(T_a(s)) with W* the value
    of arriving (1 at the goal), 0 from an externally terminal s (supplement D, V with a model).
    """
    return v[:, mdp.next_state] * (mdp.gamma_ext != 0)[None, :, None]


def model_q(model, x_states: np.ndarray, x_goals: np.ndarray, mdp: TabularMDP) -> np.ndarray:
    """(G, S, A): the Q the model's policy acts on, for either form."""
    out = q_table(model, x_states, x_goals)
    return q_from_afterstate(out, mdp) if model.form == "V" else out


def pair_policy_quality(
    q_hat: np.ndarray,
    q_star: np.ndarray,
    mdp: TabularMDP,
    goals: np.ndarray,
    tau: float,
    pairs: np.ndarray,
    values: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> float:
    """Policy quality restricted to start pairs: (sum J_hat - J_rand) / (sum J_star - J_rand) over the
    (g, s) entries where ``pairs`` (G, S) is True and s does not achieve goals[g] (supplement A's normalisation,
    taken over the pairs jointly so that pairs whose optimum equals random weigh nothing). NaN if empty.
    ``values``: the (v_hat, v_star, v_rand) of uvfa.core.policy.policy_values for these arguments, when the
    caller has them (the solves are the cost).
    """
    goals = np.asarray(goals, dtype=np.int64)
    pairs = np.asarray(pairs, dtype=bool).copy()
    if mdp.achieved is None:
        pairs[np.arange(len(goals)), goals] = False
    else:
        pairs &= np.asarray(mdp.achieved)[None, :] != goals[:, None]
    if not pairs.any():
        return math.nan
    v_hat, v_star, v_rand = values if values is not None else policy_values(q_hat, q_star, mdp, goals, tau)
    denom = float((v_star - v_rand)[pairs].sum())
    return float((v_hat - v_rand)[pairs].sum() / denom) if denom != 0 else math.nan


def scores(
    q_hat: np.ndarray,
    q_star: np.ndarray,
    mdp: TabularMDP,
    goals: np.ndarray,
    tau: float,
    held_out: np.ndarray | None = None,
) -> dict:
    """policy_quality (mean over goals, supplement A) and mse (over all (g, s, a)); with ``held_out``
    (S, G) also both on the held-out pairs and on the rest (trained). The three policy solves are made once."""
    values = policy_values(q_hat, q_star, mdp, goals, tau)
    out = {
        "policy_quality": float(np.nanmean(quality_of_values(*values, goals, mdp.achieved))),
        "mse": float(((q_hat - q_star) ** 2).mean()),
    }
    if held_out is not None:
        held = np.asarray(held_out, dtype=bool).T  # (G, S)
        err = ((q_hat - q_star) ** 2).mean(axis=2)
        for name, mask in (("held_out", held), ("trained", ~held)):
            out[f"policy_quality_{name}"] = pair_policy_quality(q_hat, q_star, mdp, goals, tau, mask, values)
            out[f"mse_{name}"] = float(err[mask].mean()) if mask.any() else math.nan
    return out


def _boot_config(cfg, steps: int) -> BootstrapConfig:
    return BootstrapConfig(
        steps=steps,
        batch_size=cfg.batch_size,
        lr=cfg.lr,
        target_update_every=cfg.target_update_every,
        goal_batch=cfg.goal_batch,
    )


def build_model_for(cfg, n_in: int, n_actions: int, seed: int):
    from uvfa.models.architectures import build_uvfa

    h = None if cfg.arch == "concat" else cfg.h
    return build_uvfa(
        cfg.arch,
        "Q",
        h,
        n_in,
        n_in,
        n_actions,
        cfg.rank,
        cfg.hidden,
        gamma=cfg.gamma,
        generator=torch.Generator().manual_seed(seed),
    )


# ------------------------------------------------------------------------------------------
# Fig. 11
# ------------------------------------------------------------------------------------------


def fig11_model(cfg: Fig11Config, name: str, prob: Problem, seed: int):
    """The seed's initial UVFA of model ``name`` (:data:`FIG11_MODELS`), states and goals with the same inputs."""
    from uvfa.models.reachability import build_model

    n_in, n_actions = prob.x.shape[1], prob.world.mdp.n_actions
    if name == "literal":
        return build_model_for(cfg, n_in, n_actions, seed)
    generator = torch.Generator().manual_seed(seed)
    return build_model(name, n_in, n_actions, cfg.rank, cfg.hidden, cfg.gamma, generator=generator)


def fig11_cell(cfg: Fig11Config, fraction: float) -> list[dict]:
    """One held-out fraction, every seed: train for ``cfg.steps`` updates with the (s, g) pairs of
    uvfa.learn.bootstrap.held_out_pairs never updated, then score. One row per seed: params,
    ``model``, ``held_out_fraction``, ``seed``, policy_quality / mse (all pairs), ``*_held_out`` and
    ``*_trained`` (see :func:`scores`), ``final_loss`` and ``diverged_at`` (0 = did not diverge;
    a diverged run has NaN scores)."""
    check_number("fig11_bootstrap.held_out_fractions", fraction, 0.0, 1.0, low_open=False)
    torch.set_num_threads(1)  # small MLPs, minibatch 20: extra threads cost more than they give
    prob = lava_problem(cfg.layout, cfg.gamma)
    goals = np.arange(prob.world.n_states)
    rows = []
    for name, seed in itertools.product(cfg.models, range(cfg.seeds)):  # every model sees the same pairs per seed
        hist = history_for(prob, cfg.history_steps, cfg.episode_length, seed)
        held = held_out_pairs(
            prob.world.n_states, prob.world.n_states, float(fraction), torch.Generator().manual_seed(10_000 + seed)
        )
        model = fig11_model(cfg, name, prob, seed)
        boot = _boot_config(cfg, cfg.steps)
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
                prob.x,
                prob.x,
                goals,
                boot,
                generator=torch.Generator().manual_seed(20_000 + seed),
                held_out=held,
                eval_every=cfg.steps,
                next_state_table=prob.world.mdp.next_state if model.form == "V" else None,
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
        q_hat = model_q(model, prob.x, prob.x, prob.world.mdp)  # (G, S, A); a V model through T
        rows.append(
            {
                **base,
                **scores(q_hat, prob.q_star, prob.world.mdp, goals, cfg.tau, held.numpy()),
                "final_loss": float(curve.loss[-1]),
                "diverged_at": 0,
            }
        )
    return rows


# ------------------------------------------------------------------------------------------
# Fig. 12
# ------------------------------------------------------------------------------------------


def fig12_split(cfg: Fig12BootstrapConfig, n_states: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(train goals, test goals), sorted state indices: a random ``train_goal_fraction`` of S."""
    from uvfa.core.goals import split_goals

    return split_goals(
        n_states,
        cfg.train_goal_fraction,
        np.random.default_rng([seed, 12]),
        param="fig12_bootstrap.train_goal_fraction",
    )


def fig12_schedule(cfg: Fig12BootstrapConfig, n_test_goals: int) -> tuple[np.ndarray, int]:
    """(steps (P,) at which to measure, 0 first; pairs per update). Samples = steps * pairs per update."""
    per_update = cfg.batch_size * (min(cfg.goal_batch, n_test_goals) if cfg.goal_batch else 1)
    top = math.log10(cfg.max_samples)
    samples = 10 ** (np.arange(0, math.floor(top * cfg.points_per_decade) + 1) / cfg.points_per_decade)
    steps = np.unique(np.ceil(np.append(samples, cfg.max_samples) / per_update).astype(np.int64))
    return np.concatenate([[0], steps[steps >= 1]]), per_update


def fig12_pretrain(cfg: Fig12BootstrapConfig, seed: int, prob: Problem | None = None):
    """The UVFA trained by direct bootstrapping on the training goals (``pretrain_steps`` updates)."""
    prob = prob or lava_problem(cfg.layout, cfg.gamma)
    train, _ = fig12_split(cfg, prob.world.n_states, seed)
    hist = history_for(prob, cfg.history_steps, cfg.episode_length, seed)
    model = build_model_for(cfg, prob.x.shape[1], prob.world.mdp.n_actions, seed)
    train_bootstrap(
        model,
        hist,
        prob.x,
        prob.x[train],
        train,
        _boot_config(cfg, cfg.pretrain_steps),
        generator=torch.Generator().manual_seed(20_000 + seed),
        eval_every=cfg.pretrain_steps,
    )
    return model


def fig12_start_model(cfg: Fig12BootstrapConfig, prob: Problem, seed: int, start: dict | None):
    """The model the continuation starts from: the seed's initial weights, overwritten by an exact copy
    of ``start`` (a state_dict, e.g. the saved pre-trained UVFA) when given."""
    model = build_model_for(cfg, prob.x.shape[1], prob.world.mdp.n_actions, seed)
    if start is not None:
        model.load_state_dict(copy.deepcopy(start), strict=True)
    return model


def fig12_continue(cfg: Fig12BootstrapConfig, seed: int, start: dict | None, prob: Problem | None = None) -> list[dict]:
    """Train on the test goals from ``start`` ('transfer') or from scratch (start None), measuring at
    :func:`fig12_schedule`. Rows: params, seed, method, samples, steps, and the scores on the test
    goals (policy_quality_test, mse_test) and on the training goals (policy_quality_train, mse_train)."""
    prob = prob or lava_problem(cfg.layout, cfg.gamma)
    train, test = fig12_split(cfg, prob.world.n_states, seed)
    hist = history_for(prob, cfg.history_steps, cfg.episode_length, seed)
    model = fig12_start_model(cfg, prob, seed, start)
    steps, per_update = fig12_schedule(cfg, len(test))
    method = "transfer" if start is not None else "scratch"

    def evaluate(m) -> dict:
        out = {}
        for split, goals in (("test", test), ("train", train)):
            s = scores(q_table(m, prob.x, prob.x[goals]), prob.q_star[goals], prob.world.mdp, goals, cfg.tau)
            out.update({f"policy_quality_{split}": s["policy_quality"], f"mse_{split}": s["mse"]})
        return out

    points = [(0, evaluate(model))]
    curve = train_bootstrap(
        model,
        hist,
        prob.x,
        prob.x[test],
        test,
        _boot_config(cfg, int(steps[-1])),
        generator=torch.Generator().manual_seed(30_000 + seed),
        eval_fn=evaluate,
        eval_at=steps[1:],
    )
    names = list(points[0][1])
    points += [(int(st), {n: float(curve.metrics[n][i]) for n in names}) for i, st in enumerate(curve.step)]
    base = {"experiment": "fig12_bootstrap", **row_params(cfg), "seed": int(seed), "method": method}
    return [{**base, "samples": st * per_update, "steps": st, **vals} for st, vals in points]


def fig12_run(cfg: Fig12BootstrapConfig, seed: int) -> tuple[list[dict], dict]:
    """One seed: pre-train on the training goals, then transfer (from an exact state_dict copy of the
    pre-trained UVFA) and scratch on the test goals. Returns the rows of :func:`fig12_continue`, transfer
    first, and that state_dict (the cell stage writes it beside the rows)."""
    check_int("fig12_bootstrap.seeds", seed, low=0)
    torch.set_num_threads(1)
    prob = lava_problem(cfg.layout, cfg.gamma)
    saved = copy.deepcopy(fig12_pretrain(cfg, seed, prob).state_dict())
    return fig12_continue(cfg, seed, saved, prob) + fig12_continue(cfg, seed, None, prob), saved


def fig12_cell(cfg: Fig12BootstrapConfig, seed: int) -> list[dict]:
    """The rows of :func:`fig12_run`."""
    return fig12_run(cfg, seed)[0]


# ------------------------------------------------------------------------------------------
# Supplement D
# ------------------------------------------------------------------------------------------


def standardised(x: np.ndarray) -> np.ndarray:
    """(S, F) -> (S, F) float32: each column minus its mean over the rows, divided by its standard deviation (the
    population one); a constant column becomes 0. Computed in float64."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] == 0:
        raise ValueError(f"x must be (states, features) with at least one row, got shape {x.shape}")
    mean, std = x.mean(axis=0), x.std(axis=0)
    z = np.divide(x - mean, std, out=np.zeros_like(x), where=std > 0)
    return z.astype(np.float32)


def entries_moved(text: str, entries: tuple[tuple[int, int], ...]) -> str:
    """LavaWorld layout ``text`` (uvfa.envs.lavaworld's format: rooms separated by blank lines) with room k's entry
    cell 'E' moved to (row, col) ``entries[k]``, which must be a free cell '.'; ValueError otherwise."""
    rooms = [block.splitlines() for block in re.split(r"\n[ \t]*\n", text.strip("\n"))]
    if len(rooms) != len(entries):
        raise ValueError(f"{len(entries)} entry cells for a layout of {len(rooms)} rooms")
    for k, (room, (r, c)) in enumerate(zip(rooms, entries)):
        if not (0 <= r < len(room) and 0 <= c < len(room[r]) and room[r][c] == "."):
            raise ValueError(f"room {k}: ({r}, {c}) is not a free cell '.'")
        room[:] = [row.replace("E", ".") for row in room]
        room[r] = room[r][:c] + "E" + room[r][c + 1 :]
    return "\n\n".join("\n".join(room) for room in rooms) + "\n"


def figd_problem(name: str, cfg: FigDConfig) -> Problem:
    """figD environment ``name`` (:data:`FIGD_ENVS`) with its inputs as ``cfg.inputs`` says."""
    kind, layout = FIGD_ENVS[name]
    if kind == "lava":
        prob = lava_problem(layout, cfg.gamma)
    elif kind == "lava_entries":
        base, entries = layout
        text = entries_moved((LAYOUT_DIR / LAVA_LAYOUTS[base][0]).read_text(), entries)
        prob = problem(world_from_text("lavaworld", text, cfg.gamma, source=name), "observation")
    else:
        prob = grid_problem(name, layout, cfg.gamma, cfg.grid_features)
    return dataclasses.replace(prob, x=standardised(prob.x)) if cfg.inputs == "standardised" else prob


def state_embeddings(model, x: np.ndarray) -> np.ndarray:
    """phi(s) (S, n); for a Q model the mean over actions of phi(s, a)."""
    with torch.no_grad():
        e = model.embed_state(torch.from_numpy(x)).double().numpy()
    return e.mean(axis=1) if e.ndim == 3 else e


def pca_2d(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(S, 2) projection on the top two principal axes (signs fixed: largest |entry| positive) and
    the fraction of variance each explains (2,)."""
    c = e - e.mean(axis=0)
    u, sv, vt = np.linalg.svd(c, full_matrices=False)
    axes = vt[:2]
    flip = np.sign(axes[np.arange(len(axes)), np.abs(axes).argmax(axis=1)])
    proj = c @ (axes * flip[:, None]).T
    var = sv**2
    frac = var[:2] / var.sum() if var.sum() > 0 else np.zeros(2)
    if proj.shape[1] < 2:
        proj = np.pad(proj, ((0, 0), (0, 2 - proj.shape[1])))
        frac = np.pad(frac, (0, 2 - len(frac)))
    return proj, frac


def plane_r2(projection: np.ndarray, cells: np.ndarray) -> float:
    """How well a 2-D projection recovers the grid's plane: R^2 of the least-squares affine map from
    the projection (S, 2) to the (row, col) of each cell (``cells`` (S, 2) or (S, 3): the last two columns),
    pooled over both coordinates."""
    target = np.asarray(cells, dtype=np.float64)[:, -2:]
    design = np.column_stack([projection, np.ones(len(projection))])
    coef, *_ = np.linalg.lstsq(design, target, rcond=None)
    resid = ((target - design @ coef) ** 2).sum()
    total = ((target - target.mean(axis=0)) ** 2).sum()
    return float(1.0 - resid / total) if total > 0 else math.nan


def figD_cell(cfg: FigDConfig, run: str) -> tuple[list[dict], dict]:
    """One 'env/model' run, every seed: learning curve rows (params, env, model, seed, step, samples,
    loss, policy_quality, mse against Q*, and ``plane_r2`` of the final embeddings on the last row,
    NaN before) and extras for the figure: ``cells`` (S, 3) (room, row, col), ``embeddings`` (seeds, S, n),
    ``projection`` (seeds, S, 2) PCA of each seed's final phi(s), ``explained`` (seeds, 2)."""
    from uvfa.models.reachability import build_model

    env_name, model_name = parse_run(run)
    torch.set_num_threads(1)
    prob = figd_problem(env_name, cfg)
    goals = goal_candidates(prob.world, cfg.lava_goals)
    x_goals, q_star = prob.x[goals], prob.q_star[goals]
    rows, embeddings, projections, explained = [], [], [], []
    for seed in range(cfg.seeds):
        hist = history_for(prob, cfg.history_steps, cfg.episode_length, seed)
        model = build_model(
            model_name,
            prob.x.shape[1],
            prob.world.mdp.n_actions,
            cfg.rank,
            cfg.hidden,
            cfg.gamma,
            generator=torch.Generator().manual_seed(seed),
        )

        def evaluate(m) -> dict:
            return scores(model_q(m, prob.x, x_goals, prob.world.mdp), q_star, prob.world.mdp, goals, cfg.tau)

        base = {
            "experiment": "figD_embeddings",
            **row_params(cfg),
            "run": run,
            "env": env_name,
            "model": model_name,
            "seed": seed,
        }
        pairs = cfg.batch_size * (min(cfg.goal_batch, len(goals)) if cfg.goal_batch else 1)
        first = evaluate(model)
        rows.append({**base, "step": 0, "samples": 0, "loss": math.nan, **first, "plane_r2": math.nan})
        try:
            curve = train_bootstrap(
                model,
                hist,
                prob.x,
                x_goals,
                goals,
                dataclasses.replace(
                    _boot_config(cfg, cfg.steps), lr_decay_from=cfg.lr_decay_from, lr_final=cfg.lr_final
                ),
                generator=torch.Generator().manual_seed(20_000 + seed),
                eval_fn=evaluate,
                eval_every=cfg.eval_every,
                next_state_table=prob.world.mdp.next_state if model.form == "V" else None,
            )
        except DivergenceError as err:
            rows.append(
                {
                    **base,
                    "step": int(err.step),
                    "samples": int(err.step) * pairs,
                    "loss": math.nan,
                    **{k: math.nan for k in first},
                    "plane_r2": math.nan,
                }
            )
            continue
        e = state_embeddings(model, prob.x)
        proj, frac = pca_2d(e)
        for i, step in enumerate(curve.step):
            last = i == len(curve.step) - 1
            rows.append(
                {
                    **base,
                    "step": int(step),
                    "samples": int(step) * pairs,
                    "loss": float(curve.loss[i]),
                    **{k: float(curve.metrics[k][i]) for k in first},
                    "plane_r2": plane_r2(proj, prob.world.cells) if last else math.nan,
                }
            )
        embeddings.append(e)
        projections.append(proj)
        explained.append(frac)
    extras = {
        "env": env_name,
        "model": model_name,
        "cells": np.asarray(prob.world.cells),
        "embeddings": np.array(embeddings),
        "projection": np.array(projections),
        "explained": np.array(explained),
    }
    return rows, extras


# ------------------------------------------------------------------------------------------
# Report-side aggregation
# ------------------------------------------------------------------------------------------


def _series(rows: list[dict], key: str, columns: tuple[str, ...], group: str | None = None) -> dict:
    """{group value: {key: (P,), col: {'mean', 'min', 'max'} (P,)}} over seeds, NaN-aware."""
    out: dict = {}
    groups = sorted({r[group] for r in rows}) if group else [None]
    for gv in groups:
        sub = [r for r in rows if group is None or r[group] == gv]
        xs = sorted({r[key] for r in sub})
        entry: dict = {key: np.array(xs, dtype=float)}
        for col in columns:
            vals = [np.array([r[col] for r in sub if r[key] == x], dtype=float) for x in xs]
            with np.errstate(all="ignore"):
                entry[col] = {
                    stat: np.array([getattr(np, "nan" + stat)(v) if np.isfinite(v).any() else np.nan for v in vals])
                    for stat in ("mean", "min", "max")
                }
        out[gv] = entry
    return out


def fig11_series(rows: list[dict]) -> dict:
    """Fig. 11's series per model: {model: {'held_out_fraction': (P,), col: {mean, min, max}}} for policy quality
    and MSE (all, held-out, trained pairs), over seeds (rows without a ``model`` column count as ``literal``)."""
    cols = ("policy_quality", "policy_quality_held_out", "policy_quality_trained", "mse", "mse_held_out", "mse_trained")
    return _series([{"model": "literal", **r} for r in rows], "held_out_fraction", cols, "model")


def fig12_series(rows: list[dict]) -> dict:
    """Fig. 12's series per method ('transfer', 'scratch'): samples and {mean, min, max} of the test
    (and train) goals' policy quality and MSE over seeds."""
    return _series(rows, "samples", ("policy_quality_test", "mse_test", "policy_quality_train", "mse_train"), "method")


def figD_series(rows: list[dict]) -> dict:
    """Supplement D's learning curves per run ('env/model'): step, samples and {mean, min, max} of
    policy quality and MSE over seeds."""
    out = _series(rows, "step", ("policy_quality", "mse", "samples"), "run")
    return out
