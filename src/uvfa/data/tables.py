"""The env stage's world and tables, and the long Q tables, as the stages write and read them back.

The env stage builds its world from the ``env`` config (:func:`env_world`) and records the config in the
artefacts' provenance (:func:`env_settings`) and the world in its states table's metadata
(:func:`uvfa.envs.world.world_metadata`); every later stage rebuilds the world from those tables
(:func:`read_world`, checked against them) instead of from params. Each reader refuses a table that does not fit
with an InputError naming the file.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from uvfa.core.config import GYM_KEYS, EnvConfig
from uvfa.core.errors import ConfigError, InputError
from uvfa.data.io import check_input_file, read_parquet, read_parquet_metadata
from uvfa.envs.world import LAYOUT_FILE_NAMES, World, check_world_name, load_world, world_from_text

__all__ = [
    "LAYOUTS_DIR",
    "check_goals",
    "check_indices",
    "env_settings",
    "env_world",
    "read_dynamics",
    "read_gym_observations",
    "read_goal_table_q",
    "read_table_q",
    "read_world",
]

#: The folder of user layout files, relative to the project: a layout file must lie under it (dvc.yaml tracks it).
LAYOUTS_DIR = "layouts"


def env_settings(cfg: EnvConfig) -> dict:
    """The env params as the artefacts' provenance records them: a gym world's keys (GYM_KEYS) only for a gym
    world, which alone reads them (so the other worlds' artefacts do not change with them)."""
    settings = dataclasses.asdict(cfg)
    if cfg.name != "gym":  # a named gym world's keys are its name's (uvfa.envs.world.GYM_WORLDS)
        settings = {k: v for k, v in settings.items() if k not in GYM_KEYS}
    return settings


def env_world(cfg: EnvConfig) -> World:
    """The world the env params select; a layout file must lie under layouts/ (a declared DVC dep)."""
    check_world_name(cfg.name)
    if cfg.name in LAYOUT_FILE_NAMES and cfg.layout_file:
        path = Path(cfg.layout_file)
        inside = Path(os.path.normpath(path)).parts[:1] == (LAYOUTS_DIR,)
        if path.is_absolute() or not inside:
            raise ConfigError(
                f"env.layout_file: must be a path under {LAYOUTS_DIR}/ (which dvc.yaml tracks), got {cfg.layout_file!r}"
            )
    return load_world(cfg)


def read_dynamics(dynamics_path: str, n_s: int, n_a: int, states_path: str) -> np.ndarray:
    """(S, A) next_state of the env stage's dynamics table, checked to hold every (state, action) once."""
    dyn = read_parquet(dynamics_path, ["state", "action", "next_state"])
    if len(dyn) != n_s * n_a:
        raise InputError(f"{dynamics_path}: {len(dyn)} rows, expected {n_s} states x {n_a} actions")
    check_indices(dyn["state"].to_numpy(), n_s, "states", dynamics_path, states_path)
    check_indices(dyn["action"].to_numpy(), n_a, "actions", dynamics_path, states_path)
    check_indices(dyn["next_state"].to_numpy(), n_s, "states", dynamics_path, states_path)
    next_state = np.full((n_s, n_a), -1, dtype=np.int64)
    next_state[dyn["state"].to_numpy(), dyn["action"].to_numpy()] = dyn["next_state"].to_numpy()
    if (next_state < 0).any():
        raise InputError(f"{dynamics_path}: has missing or repeated (state, action) rows")
    return next_state


def read_gym_observations(path: str, n_states: int, states_path: str) -> np.ndarray | None:
    """(S, D) float32: a gym world's observation of every state (the env's own, flattened), from the env stage's long
    table (state, index, value); None where the table has no rows (``env.observations: false``)."""
    frame = read_parquet(path, ["state", "index", "value"])
    if len(frame) == 0:
        return None
    state, index = frame["state"].to_numpy(), frame["index"].to_numpy()
    check_indices(state, n_states, "states", path, states_path)
    n_d = int(index.max()) + 1
    if index.min() < 0 or len(frame) != n_states * n_d:
        raise InputError(f"{path}: {len(frame)} rows, expected {n_states} states x {n_d} observation entries")
    obs = np.full((n_states, n_d), np.nan, dtype=np.float32)
    obs[state, index] = frame["value"].to_numpy(dtype=np.float32)
    if np.isnan(obs).any():
        raise InputError(f"{path}: has missing or repeated (state, index) rows")
    return obs


def _read_gym_world(states_path: str, dynamics_path: str | None, meta: dict) -> World:
    from uvfa.envs.gym_world import world_from_tables

    if dynamics_path is None:
        raise InputError(f"{states_path}: a gym world is rebuilt from its tables and needs the dynamics table too")
    columns = read_parquet_metadata(states_path).get("columns", {})
    wanted = ["state", "room", "row", "col", "goal", "gamma_ext"] + (["dir"] if "dir" in columns else [])
    states = read_parquet(states_path, wanted)
    if not np.array_equal(states["state"].to_numpy(), np.arange(len(states))):
        raise InputError(f"{states_path}: states must be numbered 0 .. S-1 in order")
    try:
        n_a = int(meta["n_actions"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{states_path}: metadata lacks n_actions (rerun the env stage)") from None
    next_state = read_dynamics(dynamics_path, len(states), n_a, states_path)
    return world_from_tables(meta, states, next_state, states_path)


def read_world(states_path: str, dynamics_path: str | None = None) -> World:
    """The world of the env stage's tables, rebuilt from the states table's metadata and checked against the tables
    (a gym world from the tables themselves: it needs ``dynamics_path``)."""
    check_input_file(states_path)
    meta = read_parquet_metadata(states_path)
    if isinstance(meta, dict) and meta.get("kind") == "gym":
        return _read_gym_world(states_path, dynamics_path, meta)
    states = read_parquet(states_path, ["state", "room", "row", "col", "gamma_ext"])
    try:
        kind, text, gamma = meta["kind"], meta["layout"], float(meta["gamma"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{states_path}: metadata lacks kind, layout or gamma (rerun the env stage)") from None
    try:
        world = world_from_text(kind, text, gamma, source=str(states_path))
    except ConfigError as exc:
        raise InputError(f"{states_path}: the layout in its metadata does not parse ({exc})") from None
    if not np.array_equal(states["state"].to_numpy(), np.arange(len(states))):
        raise InputError(f"{states_path}: states must be numbered 0 .. S-1 in order")
    if not np.array_equal(states[["room", "row", "col"]].to_numpy(), world.cells):
        raise InputError(f"{states_path}: state cells do not match the layout in its metadata")
    if not np.allclose(states["gamma_ext"].to_numpy(np.float64), world.mdp.gamma_ext):
        raise InputError(f"{states_path}: gamma_ext does not match the layout and gamma in its metadata")
    if dynamics_path is not None:
        next_state = read_dynamics(dynamics_path, world.n_states, world.n_actions, states_path)
        if not np.array_equal(next_state, world.mdp.next_state):
            raise InputError(f"{dynamics_path}: transitions do not match the layout in {states_path}")
    return world


def check_indices(values: np.ndarray, bound: int, what: str, path: str, other: str) -> None:
    """An InputError unless every value lies in [0, bound)."""
    if len(values) and (values.min() < 0 or values.max() >= bound):
        raise InputError(f"{path}: has {what} outside the {bound} that {other} describes")


def check_goals(goals: np.ndarray, n_goals: int, path: str, states_path: str) -> None:
    """An InputError unless ``goals`` are distinct goals of the world (a goal table's goal column; states where
    goals are states)."""
    if len(goals) == 0:
        raise InputError(f"{path}: lists no goals")
    check_indices(goals, n_goals, "goals", path, states_path)
    if len(np.unique(goals)) != len(goals):
        raise InputError(f"{path}: lists a goal more than once")


def read_table_q(path: str, goals: np.ndarray, n_states: int, n_actions: int) -> np.ndarray:
    """A long (goal, state, action, value) table as (G, S, A) for the given goals."""
    return _table_q(read_parquet(path, ["goal", "state", "action", "value"]), path, goals, n_states, n_actions)


def read_goal_table_q(path: str, n_states: int, n_actions: int) -> tuple[np.ndarray, np.ndarray]:
    """(goals, Q) of a long (goal, state, action, value) table for every goal it holds: the sorted distinct goals
    (G,) and (G, S, A), the file read once."""
    frame = read_parquet(path, ["goal", "state", "action", "value"])
    goals = np.unique(frame["goal"].to_numpy())
    return goals, _table_q(frame, path, goals, n_states, n_actions)


def _table_q(frame, path: str, goals: np.ndarray, n_states: int, n_actions: int) -> np.ndarray:
    goal_pos = {int(g): i for i, g in enumerate(goals)}
    frame = frame[frame["goal"].isin(goal_pos)]
    if len(frame) != len(goals) * n_states * n_actions:
        raise InputError(f"{path}: does not hold every (state, action) for the {len(goals)} goals asked for")
    q = np.full((len(goals), n_states, n_actions), np.nan)
    gi = frame["goal"].map(goal_pos).to_numpy()
    q[gi, frame["state"].to_numpy(), frame["action"].to_numpy()] = frame["value"].to_numpy()
    if np.isnan(q).any():
        raise InputError(f"{path}: has missing or repeated (goal, state, action) rows")
    return q
