"""Shared plumbing of the stage scripts: params, one-line errors, environment tables.

Only the stages read params.yaml; the library gets typed configs.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from uvfa.config import SECTIONS, EnvConfig, from_mapping
from uvfa.envs import World, make_world, world_from_text
from uvfa.errors import ConfigError, InputError, UvfaError
from uvfa.gridworld import Layout, TabularMDP, parse_layout
from uvfa.io import read_parquet, read_parquet_metadata

LAYOUTS_DIR = "layouts"


def parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--params", default="params.yaml", help="params file (default: params.yaml)")
    return p


def load_params(path: str | Path) -> dict:
    path = Path(path)
    try:
        params = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: params file not found") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})".replace("\n", " ")) from None
    if not isinstance(params, dict):
        raise ConfigError(f"{path}: must be a mapping of sections")
    return params


def config(params: dict, name: str):
    """The validated typed config of section ``name``."""
    return from_mapping(SECTIONS[name], name, params.get(name))


def as_dict(cfg) -> dict:
    import dataclasses

    return dataclasses.asdict(cfg)


def env_world(cfg: EnvConfig) -> World:
    """The world the env params select; a layout file must lie under layouts/ (a declared DVC dep)."""
    if cfg.name in ("file", "lava_file") and cfg.layout_file:
        path = Path(cfg.layout_file)
        inside = Path(os.path.normpath(path)).parts[:1] == (LAYOUTS_DIR,)
        if path.is_absolute() or not inside:
            raise ConfigError(
                f"env.layout_file: must be a path under {LAYOUTS_DIR}/ (which dvc.yaml tracks), got {cfg.layout_file!r}"
            )
    return make_world(cfg.name, cfg.layout_file, cfg.gamma)


def world_metadata(world: World, gamma: float) -> dict:
    """What read_world needs to rebuild the world, for the truth stage's table metadata."""
    return {"kind": world.kind, "layout": world.text, "gamma": gamma, "height": world.height, "width": world.width,
            "n_rooms": world.n_rooms, "n_actions": world.n_actions, "channels": ",".join(world.channels)}


def read_world(states_path: str, dynamics_path: str | None = None) -> World:
    """The world of the truth stage's tables, rebuilt from the states table's metadata and checked against the tables."""
    states = read_parquet(states_path, ["state", "room", "row", "col", "gamma_ext"])
    meta = read_parquet_metadata(states_path)
    try:
        kind, text, gamma = meta["kind"], meta["layout"], float(meta["gamma"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{states_path}: metadata lacks kind, layout or gamma (rerun the truth stage)") from None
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
        dyn = read_parquet(dynamics_path, ["state", "action", "next_state"])
        n_s, n_a = world.n_states, world.n_actions
        if len(dyn) != n_s * n_a:
            raise InputError(f"{dynamics_path}: {len(dyn)} rows, expected {n_s} states x {n_a} actions")
        check_indices(dyn["state"].to_numpy(), n_s, "states", dynamics_path, states_path)
        check_indices(dyn["action"].to_numpy(), n_a, "actions", dynamics_path, states_path)
        next_state = np.full((n_s, n_a), -1, dtype=np.int64)
        next_state[dyn["state"].to_numpy(), dyn["action"].to_numpy()] = dyn["next_state"].to_numpy()
        if not np.array_equal(next_state, world.mdp.next_state):
            raise InputError(f"{dynamics_path}: transitions do not match the layout in {states_path}")
    return world


def read_env(states_path: str, dynamics_path: str) -> tuple[Layout, TabularMDP]:
    """Gridworld layout and tabular model from the truth stage's tables (the four-rooms experiments)."""
    world = read_world(states_path, dynamics_path)
    if world.kind != "gridworld":
        raise InputError(
            f"{states_path}: this needs a gridworld (env.name four_rooms or file), but the tables hold a {world.kind}"
        )
    return parse_layout(world.text, source=str(states_path)), world.mdp


def check_indices(values: np.ndarray, bound: int, what: str, path: str, other: str) -> None:
    """An InputError unless every value lies in [0, bound)."""
    if len(values) and (values.min() < 0 or values.max() >= bound):
        raise InputError(f"{path}: has {what} outside the {bound} that {other} describes")


def read_table_q(path: str, goals: np.ndarray, n_states: int, n_actions: int) -> np.ndarray:
    """A long (goal, state, action, value) table as (G, S, A) for the given goals."""
    frame = read_parquet(path, ["goal", "state", "action", "value"])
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


def run(main: Callable[[], None]) -> None:
    """Run a stage's main; a UvfaError becomes one line on stderr and exit status 2.

    BLAS runs on one thread: LAPACK's results (the SVD, linear solves) differ in the last bits with
    the thread count, and the artefacts must not depend on the machine.
    """
    from threadpoolctl import threadpool_limits

    try:
        with threadpool_limits(limits=1):
            main()
    except UvfaError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    except MemoryError:
        print("error: out of memory; lower the step or update counts in params.yaml", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        sys.exit(130)
