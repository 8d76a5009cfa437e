"""Reachability embeddings (supplement D; ``figD_embeddings``): h = gamma ** D learned by bootstrapping.

Each cell is one "env-model" run (:func:`parse_run`): a world of the one registry, uvfa.envs.world.WORLDS, by
figD's own name for it (:data:`FIGD_ENVS`) or by its registry name (any that its name alone builds, a named gym world
whose goals are sets of states included: :data:`FIGD_WORLDS`), built by ``make_world(name, None, gamma)``; goals the
world's (G; all of them, or all but lava: ``lava_goals``), and one of supplement D's models
(uvfa.models.reachability.MODELS). V models learn by V-only bootstrapping with the world's model T
(uvfa.learn.bootstrap, supplement D), Q by Equation 1, the pseudo-reward on entering a goal (achieved(s') = g, the
history's next_achieved); every seed's learning curve of policy quality and MSE against ``World.q_star`` (G, S, A),
then a 2-D PCA of the final state embeddings and how well it recovers the grid's plane (:func:`pca_2d`,
:func:`plane_r2`).

Inputs (:func:`figd_inputs`, :func:`figd_goal_inputs`): phi reads LavaWorld's flattened pixel observations (section
4.2), the gridworlds' ``grid_features`` (one-hot cells or coordinates), a gym world's own observation; psi reads the
same rows for its goals where goals are states, and ``goal_set_features`` of the goal's cell (``World.goal_features``)
where goals are sets of states (a goal has no one observation); both standardised per feature over their rows (the
states; the goals) or raw (``inputs``). The shared models (``ds_shared``, ``da_shared``: phi = psi) need goals that
are states and are refused on the other worlds.

Seeds. For seed ``k``: history ``np.random.default_rng([k, 11])`` (uvfa.experiments.bootstrapping.history_for);
model init ``torch.Generator().manual_seed(k)``; training draws ``manual_seed(20_000 + k)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pandas as pd
import torch

from uvfa.core.errors import ConfigError
from uvfa.core.metrics import held_out_scores
from uvfa.core.validate import Config, check_choice, check_flag, check_int, check_nonempty, check_number, param
from uvfa.data.io import read_csvs, write_csv
from uvfa.envs.world import NAME_BUILT_WORLDS, STATE_GOAL_NAMES, World, make_world
from uvfa.experiments.bootstrapping import BootFields, boot_config, history_for, pairs_per_update
from uvfa.experiments.common import (
    WORLD_ORDER,
    CellResult,
    ExperimentFields,
    Sweep,
    goal_inputs,
    model_q,
    row_params,
)
from uvfa.learn.bootstrap import DivergenceError, train_bootstrap
from uvfa.models.reachability import MODELS
from uvfa.plots import bootstrap as bootstrap_plots

__all__ = [
    "FIGD",
    "figD_cell_result",
    "figD_report",
    "FIGD_ENVS",
    "FIGD_WORLDS",
    "FIGD_INPUTS",
    "GRID_FEATURES",
    "FigDConfig",
    "check_run",
    "figD_cell",
    "figd_goal_inputs",
    "figd_inputs",
    "figd_world",
    "parse_run",
    "pca_2d",
    "plane_r2",
    "standardised",
    "state_embeddings",
]

#: figD's own names for its environments (the public names of experiments/params.yaml's runs) -> the world's name in
#: the registry (uvfa.envs.world.WORLDS); a run may also name any registered world that its name alone builds
#: (uvfa.envs.world.NAME_BUILT_WORLDS: four_rooms, one_room_7x7, minigrid_empty_5x5, ...). These are: the 8x8
#: four-rooms (uvfa.envs.gridworld.FOUR_ROOMS_8X8), the 2-room 10x10 LavaWorld, the same with each room's entry cell beside its own door (uvfa.envs.lavaworld.LAVA_2X10_PORTAL_ENTRIES)
#: and the open 8x8 grid (uvfa.envs.gridworld.OPEN_GRID_8X8).
FIGD_ENVS = {
    "four_rooms_8x8": "four_rooms_8x8",
    "lava_2x10": "two_rooms_10x10",
    "lava_2x10_portal": "two_rooms_10x10_portal",
    "open_grid_8x8": "open_grid_8x8",
}

#: every env name a run may take: figD's own, then the registry's
FIGD_WORLDS = (*FIGD_ENVS, *(n for n in NAME_BUILT_WORLDS if n not in FIGD_ENVS))

GRID_FEATURES = ("onehot", "coords")
#: figD_embeddings.inputs: the networks' inputs as they are, or standardised per feature over the states.
FIGD_INPUTS = ("raw", "standardised")


def parse_run(run: str, param: str = "figD_embeddings.runs") -> tuple[str, str]:
    """'env-model' (or 'env/model') -> (env, model); a ConfigError naming ``param`` otherwise, and for a shared model
    (phi = psi: ``ds_shared``, ``da_shared``) on a world whose goals are sets of states, whose goals have no state's
    inputs for the one network to read.

    The params use '-' so that each run names a DVC matrix cell (figD_embeddings_cell@env-model).
    """
    parts = run.replace("/", "-", 1).split("-") if isinstance(run, str) else []
    if len(parts) != 2 or parts[0] not in FIGD_WORLDS or parts[1] not in MODELS:
        raise ConfigError(
            f"{param}: each run must be 'env/model' with env one of {', '.join(FIGD_ENVS)} or a registered world that "
            f"its name alone builds ({', '.join(n for n in FIGD_WORLDS if n not in FIGD_ENVS)}) and model one of "
            f"{', '.join(MODELS)}, got {run!r}"
        )
    env, model = parts
    if MODELS[model][2] and FIGD_ENVS.get(env, env) not in STATE_GOAL_NAMES:
        unshared = ", ".join(m for m, (_, _, shared) in MODELS.items() if not shared)
        raise ConfigError(
            f"{param}: {model} shares one network between phi and psi (phi = psi, supplement D), so goals must be "
            f"states; {env}'s goals are sets of states (use {unshared}), got {run!r}"
        )
    return env, model


def check_run(param: str, run: str) -> None:
    """One figD run, 'env-model' (or 'env/model'), as :func:`parse_run` reads it."""
    parse_run(run, param=param)


@dataclass(frozen=True)
class FigDConfig(Config):
    """``figD_embeddings``: supplement D, the world's goals (all of them, or all but lava: ``lava_goals``; states in
    the paper's worlds, sets of states in a gym world), h = gamma ** D; learning curves of policy quality.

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
    beside its own door, so that steps are symmetric: :data:`LAVA_2X10_PORTAL_ENTRIES`), ``open_grid_8x8`` (for the
    embedding projection), or any registered world that its name alone builds (``four_rooms``, ``two_rooms_7x7``,
    a named gym world such as ``minigrid_empty_5x5`` whose goals are sets of states, ...: :data:`FIGD_WORLDS`); model
    one of ``ds_shared`` (V, D_S, phi = psi) and ``da_shared`` (V, D_A, phi = psi_2), supplement D's main models;
    ``ds_unshared`` and ``da_unshared`` (separate phi and psi networks, the ablation); ``q`` (Q, D_S, phi(s, a)).
    The shared models need goals that are states: on a world whose goals are sets of states they are refused."""
    seeds: int = BootFields.seeds(3)
    gamma: float = BootFields.gamma()
    rank: int = BootFields.rank()
    hidden: int = BootFields.hidden()
    steps: int = param(10000, check_int)
    """updates per run."""
    eval_every: int = ExperimentFields.eval_every(500, check_int)
    batch_size: int = BootFields.batch_size()
    goal_batch: int = BootFields.goal_batch()
    lr: float = BootFields.lr()
    target_update_every: int = BootFields.target_update_every()
    history_steps: int = BootFields.history_steps()
    episode_length: int = BootFields.episode_length()
    grid_features: str = param("onehot", check_choice, GRID_FEATURES)
    """inputs on the gridworlds: ``onehot`` | ``coords``."""
    goal_set_features: str = ExperimentFields.goal_set_features()
    inputs: str = param("standardised", check_choice, FIGD_INPUTS)
    """the networks' inputs: ``raw`` (the features as they are: LavaWorld's binary pixel channels, section 4.2) or
    ``standardised`` (each input feature shifted and scaled to mean 0 and variance 1 over the world's states; psi's
    inputs of goals that are sets of states over the goals; a constant feature set to 0; :func:`standardised`). The paper states no preprocessing. On the 2-room LavaWorld the
    two rooms' static pixels differ in about 80 inputs against about 2 for a move, and with raw inputs the rooms'
    embeddings fly apart (``inputs: raw`` in a copy of experiments/params.yaml shows it)."""
    lr_decay_from: float = param(0.5, check_number, 0.0, 1.0, False, False)
    """Adam's learning rate is ``lr`` for this fraction of the updates, then decays geometrically to
    ``lr * lr_final`` at the last (uvfa.learn.bootstrap.lr_at); 1 = constant. The paper states no schedule."""
    lr_final: float = param(0.1, check_number, 0.0, 1.0, True, False)
    """the learning rate at the last update as a fraction of ``lr``, in (0, 1]; 1 = constant."""
    lava_goals: bool = param(False, check_flag)
    """whether the lava cells of ``lava_2x10`` are goals (supplement D says G = S; the paper does not say whether a
    deadly cell is a goal); false: goals are the other states, trained on and scored (the lava cells stay states).
    A lava goal asks the agent to die on one cell, and an arrival value that is 0 on entering lava everywhere but at
    that one goal is what a distance cannot express (``python scripts/figd_ceiling.py`` measures what each distance
    form can express on a figD world)."""
    tau: float = BootFields.tau()


# --- the world and its inputs ------------------------------------------------------------------------------------


def figd_world(name: str, gamma: float) -> World:
    """figD environment ``name`` (one of :data:`FIGD_WORLDS`): the registry's world it names (through
    :data:`FIGD_ENVS` for figD's own names)."""
    return make_world(FIGD_ENVS.get(name, name), None, gamma)


def standardised(x: np.ndarray) -> np.ndarray:
    """(S, F) -> (S, F) float32: each column minus its mean over the rows, divided by its standard deviation (the
    population one); a constant column becomes 0. Computed in float64."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] == 0:
        raise ValueError(f"x must be (states, features) with at least one row, got shape {x.shape}")
    mean, std = x.mean(axis=0), x.std(axis=0)
    z = np.divide(x - mean, std, out=np.zeros_like(x), where=std > 0)
    return z.astype(np.float32)


def figd_inputs(world: World, cfg: FigDConfig) -> np.ndarray:
    """(S, F) float32, phi's inputs (and psi's where goals are states): a gridworld's ``cfg.grid_features``, a
    LavaWorld's flattened pixel observations, a gym world's own observation (``World.features``),
    :func:`standardised` over the states when ``cfg.inputs`` says."""
    x = world.features(cfg.grid_features if world.kind == "gridworld" else "observation")
    return standardised(x) if cfg.inputs == "standardised" else x


def figd_goal_inputs(world: World, cfg: FigDConfig, x: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """(K, F_g) float32, psi's inputs of ``goals`` (K,) where phi reads ``x`` (S, F, :func:`figd_inputs`): the rows
    ``x[goals]`` where goals are states; where goals are sets of states, ``cfg.goal_set_features`` of the goals'
    cells (``World.goal_features``), :func:`standardised` over every goal when ``cfg.inputs`` says."""
    if world.goals_are_states:
        return goal_inputs(world, x, cfg.goal_set_features, goals)
    x_goals = goal_inputs(world, x, cfg.goal_set_features)
    x_goals = standardised(x_goals) if cfg.inputs == "standardised" else x_goals
    return x_goals[np.asarray(goals, dtype=np.int64)]


# --- the embeddings ----------------------------------------------------------------------------------------------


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


# --- the cell ----------------------------------------------------------------------------------------------------


def figD_cell(cfg: FigDConfig, run: str) -> tuple[list[dict], dict]:
    """One 'env/model' run, every seed: learning curve rows (params, env, model, seed, step, samples (updates x
    pairs per update over the K goals), loss, policy_quality, mse against Q* (K, S, A) of the goals, and
    ``plane_r2`` of the final embeddings on the last row, NaN before) and extras for the figure: ``cells`` (S, 3) (room, row, col), ``embeddings`` (seeds, S, n),
    ``projection`` (seeds, S, 2) PCA of each seed's final phi(s), ``explained`` (seeds, 2)."""
    from uvfa.models.reachability import build_model

    env_name, model_name = parse_run(run)
    torch.set_num_threads(1)
    world = figd_world(env_name, cfg.gamma)
    x, mdp = figd_inputs(world, cfg), world.mdp
    goals = world.goal_candidates(cfg.lava_goals)
    x_goals, q_star = figd_goal_inputs(world, cfg, x, goals), world.q_star[goals]
    rows, embeddings, projections, explained = [], [], [], []
    for seed in range(cfg.seeds):
        hist = history_for(world, cfg.history_steps, cfg.episode_length, seed)
        model = build_model(
            model_name,
            x.shape[1],
            mdp.n_actions,
            cfg.rank,
            cfg.hidden,
            cfg.gamma,
            generator=torch.Generator().manual_seed(seed),
            n_goal_features=x_goals.shape[1],
        )

        def evaluate(m) -> dict:
            return held_out_scores(model_q(m, x, x_goals, mdp), q_star, mdp, goals, cfg.tau)

        base = {
            "experiment": "figD_embeddings",
            **row_params(cfg),
            "run": run,
            "env": env_name,
            "model": model_name,
            "seed": seed,
        }
        pairs = pairs_per_update(cfg, len(goals))
        first = evaluate(model)
        rows.append({**base, "step": 0, "samples": 0, "loss": math.nan, **first, "plane_r2": math.nan})
        try:
            curve = train_bootstrap(
                model,
                hist,
                x,
                x_goals,
                goals,
                boot_config(cfg, cfg.steps),  # lr_decay_from and lr_final too, by name
                generator=torch.Generator().manual_seed(20_000 + seed),
                eval_fn=evaluate,
                eval_every=cfg.eval_every,
                next_state_table=mdp.next_state if model.form == "V" else None,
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
        e = state_embeddings(model, x)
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
                    "plane_r2": plane_r2(proj, world.cells) if last else math.nan,
                }
            )
        embeddings.append(e)
        projections.append(proj)
        explained.append(frac)
    extras = {
        "env": env_name,
        "model": model_name,
        "cells": np.asarray(world.cells),
        "embeddings": np.array(embeddings),
        "projection": np.array(projections),
        "explained": np.array(explained),
    }
    return rows, extras


def figD_report(out: Path, results: pd.DataFrame, cell_files) -> None:
    """Supplement D: the learning curves of every run, projection.csv (every cell's PCA projections) and the
    projection of the open grid's first run and seed (or the first run's where no open grid ran)."""
    bootstrap_plots.figD_curves(out / "figD_embeddings.png", results.to_dict("records"))
    projections = read_csvs(cell_files("_projection"))
    write_csv(out / "projection.csv", projections)
    grid = projections[projections["run"].str.startswith("open_grid")]
    pick = grid if len(grid) else projections
    if len(pick):
        first = pick[(pick["run"] == pick["run"].iloc[0]) & (pick["seed"] == pick["seed"].min())]
        bootstrap_plots.figD_projection(
            out / "figD_projection.png",
            first[["row", "col"]].to_numpy(),
            first[["x", "y"]].to_numpy(),
            title=f"{first['run'].iloc[0]}, seed {int(first['seed'].iloc[0])}: PCA of the learned state embeddings",
        )


def figD_cell_result(cfg: FigDConfig, run: str) -> CellResult:
    """:func:`figD_cell` as a cell: its rows, and the PCA projection of each seed's state embeddings as the
    ``extras`` output (run, seed, state, row, col, x, y)."""
    rows, extras = figD_cell(cfg, run)
    cells = np.asarray(extras["cells"])[:, -2:]
    proj = np.asarray(extras["projection"])  # (seeds, S, 2); empty if every seed diverged
    n_seeds = proj.shape[0] if proj.ndim == 3 else 0
    s = cells.shape[0]
    frame = pd.DataFrame(
        {
            "run": run,
            "seed": np.repeat(np.arange(n_seeds), s),
            "state": np.tile(np.arange(s), n_seeds),
            "row": np.tile(cells[:, 0], n_seeds),
            "col": np.tile(cells[:, 1], n_seeds),
            "x": proj[..., 0].ravel() if n_seeds else [],
            "y": proj[..., 1].ravel() if n_seeds else [],
        }
    )
    return CellResult(rows, {"extras": frame})


#: the sweep of this protocol (uvfa.experiments.registry lists it)
FIGD = Sweep(
    FigDConfig,
    "runs",
    str,
    figD_cell_result,
    "run",
    "{}.csv",
    "figD_embeddings",
    WORLD_ORDER,
    figD_report,
    ("extras",),
)
