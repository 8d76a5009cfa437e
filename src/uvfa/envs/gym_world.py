"""A ``gym`` world: any deterministic, discrete-action Gymnasium env as a tabular :class:`~uvfa.envs.world.World`.

``env.name: gym`` with ``env.id`` (any registered id), ``env.kwargs`` (passed to ``gym.make``), ``env.seed`` (the
reset seed: it fixes a procedurally generated layout), ``env.actions`` (the env's action indices kept; empty: all),
``env.max_states``, ``env.goal`` (the achieved-goal function: ``agent_cell`` or ``module:function``) and
``env.state_key`` (the state's identity: ``minigrid``, Minigrid's own ``hash()``, or ``module:function``).

The states are those reachable from the reset state, found by breadth-first search over copies of the env
(uvfa.envs.gym_enum.enumerate_world: determinism checked on every (state, action), truncation ignored). A state the
step into which terminates the episode is externally terminal: gamma_ext = 0 there and it is absorbing; every other
state has gamma_ext = ``env.gamma``. Each state achieves the goal ``env.goal`` gives it; a goal is one such value,
the set of states that achieve it (uvfa.core.goals), numbered in order of first appearance. Minigrid's FourRooms
at seed 0 with actions [0, 1, 2] (left, right, forward) has 1,040 states (260 cells x 4 headings) and 260 goals.

The env stage writes the world as tables; every later stage rebuilds it from them (:func:`world_from_tables`), so
only the env and generate stages build the env (uvfa.data.experience.env_walk steps the real env for the latter).
"""

from __future__ import annotations

import json

import numpy as np

from uvfa.core.errors import ConfigError, InputError
from uvfa.core.mdp import TabularMDP
from uvfa.envs.gym_enum import (
    GOAL_BUILTINS,
    KEY_BUILTINS,
    Enumeration,
    enumerate_world,
    grid_walls,
    make_env,
    resolve_function,
)
from uvfa.envs.lavaworld import FREE, WALL
from uvfa.envs.world import World

__all__ = ["cells_and_terrain", "enumerate_env", "gym_mdp", "gym_world", "gym_metadata", "world_from_tables"]


def enumerate_env(cfg, keep_copies: bool = False) -> tuple[Enumeration, np.ndarray | None]:
    """The env the ``env`` config names, enumerated (uvfa.envs.gym_enum.enumerate_world), and its walls (H, W)
    (uvfa.envs.gym_enum.grid_walls, None without a grid), from the one env built; keep_copies keeps a copy of the
    env standing in each state (uvfa.data.experience.env_walk steps the real env from them)."""
    goal_fn = resolve_function(cfg.goal, "env.goal", GOAL_BUILTINS)
    key_fn = resolve_function(cfg.state_key, "env.state_key", KEY_BUILTINS)
    env, first = make_env(cfg.id, dict(cfg.kwargs), cfg.seed)
    if cfg.state_key == "minigrid" and not hasattr(env.unwrapped, "hash"):
        raise ConfigError(
            f"env.state_key: minigrid (Minigrid's own hash()) needs a Minigrid env, and {cfg.id!r} is not one; "
            "give module:function"
        )
    enum = enumerate_world(
        env,
        first,
        tuple(cfg.actions) or None,
        cfg.max_states,
        goal_fn,
        key_fn,
        keep_copies=keep_copies,
        goal_name=cfg.goal,
        key_name=cfg.state_key,
    )
    return enum, grid_walls(env)  # the env given is never stepped: its grid is the reset layout


def cells_and_terrain(enum: Enumeration, walls: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(cells (S, 3), terrain (1, H, W)): the agent's cells on the env's grid, or, for an env without cells, the
    states in one row (state s at column s)."""
    n = len(enum.keys)
    if enum.cells is None:
        return np.stack([np.zeros(n, np.int64), np.zeros(n, np.int64), np.arange(n)], axis=1), np.full(
            (1, 1, n), FREE, np.uint8
        )
    cells = np.concatenate([np.zeros((n, 1), np.int64), enum.cells.astype(np.int64)], axis=1)
    if walls is None:
        h, w = int(cells[:, 1].max()) + 1, int(cells[:, 2].max()) + 1
        walls = np.ones((h, w), dtype=bool)
        walls[cells[:, 1], cells[:, 2]] = False
    terrain = np.where(walls, WALL, FREE).astype(np.uint8)
    terrain[cells[:, 1], cells[:, 2]] = FREE  # a door or an object the agent stands on is a cell of the map
    return cells, terrain[None]


def gym_mdp(enum: Enumeration, gamma: float) -> TabularMDP:
    """The enumeration's tabular model: gamma_ext = 0 at its terminal states, ``gamma`` elsewhere."""
    return TabularMDP(
        np.asarray(enum.next_state, dtype=np.int64),
        np.where(enum.terminal, 0.0, gamma),
        np.asarray(enum.achieved, dtype=np.int64),
    )


def _goal_cells(cells: np.ndarray, achieved: np.ndarray, n_goals: int) -> np.ndarray:
    """(G, 3): each goal's cell, that of its first state (the lowest index)."""
    first = np.full(n_goals, len(achieved), dtype=np.int64)
    np.minimum.at(first, achieved, np.arange(len(achieved)))
    return cells[first]


def _map_text(terrain: np.ndarray) -> str:
    return "\n".join("".join("w" if c == WALL else " " for c in row) for row in terrain[0]) + "\n"


def gym_world(cfg) -> World:
    """The World of the ``env`` config's Gymnasium env (see the module doc)."""
    enum, walls = enumerate_env(cfg)
    cells, terrain = cells_and_terrain(enum, walls)
    mdp = gym_mdp(enum, cfg.gamma)
    achieved = mdp.achieved
    return World(
        "gym",
        _map_text(terrain),
        mdp,
        cells,
        terrain,
        np.asarray(enum.observations, dtype=np.float32),
        (),
        dirs=None if enum.dirs is None else np.asarray(enum.dirs, dtype=np.int64),
        goal_cells=_goal_cells(cells, achieved, mdp.n_goals),
        goal_values=tuple(repr(v) for v in enum.goal_values),
    )


def gym_metadata(world: World) -> dict:
    """What :func:`world_from_tables` needs beyond the states table's columns, for its metadata."""
    return {
        "goal_values": json.dumps(list(world.goal_values)),
        "goal_cells": json.dumps(world.goal_cells.tolist()),
        "observation_size": int(world.observations.shape[1]) if world.observations is not None else 0,
    }


def world_from_tables(meta: dict, states, next_state: np.ndarray, source: str) -> World:
    """A gym World from the env stage's tables: ``states`` (a frame with state, room, row, col, goal, gamma_ext and
    dir where the world has headings), ``next_state`` (S, A) from the dynamics table, ``meta`` the states table's
    metadata (layout, goal_values, goal_cells). Its observations are not read (None)."""
    try:
        text = meta["layout"]
        goal_values = tuple(json.loads(meta["goal_values"]))
        goal_cells = np.asarray(json.loads(meta["goal_cells"]), dtype=np.int64).reshape(-1, 3)
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{source}: metadata lacks a gym world's layout, goal_values or goal_cells") from None
    rows = text.splitlines()
    terrain = np.array([[WALL if c == "w" else FREE for c in row] for row in rows], dtype=np.uint8)[None]
    achieved = states["goal"].to_numpy(np.int64)
    try:
        mdp = TabularMDP(next_state, states["gamma_ext"].to_numpy(np.float64), achieved)
    except ValueError as exc:
        raise InputError(f"{source}: {exc}") from None
    if len(goal_values) != mdp.n_goals or len(goal_cells) != mdp.n_goals:
        raise InputError(f"{source}: {mdp.n_goals} goals in the goal column, {len(goal_values)} in the metadata")
    return World(
        "gym",
        text,
        mdp,
        states[["room", "row", "col"]].to_numpy(np.int64),
        terrain,
        None,
        (),
        dirs=states["dir"].to_numpy(np.int64) if "dir" in states.columns else None,
        goal_cells=goal_cells,
        goal_values=goal_values,
    )
