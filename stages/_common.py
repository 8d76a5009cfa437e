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
from uvfa.errors import ConfigError, InputError, UvfaError
from uvfa.gridworld import Layout, TabularMDP, load_layout, parse_layout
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


def env_layout(cfg: EnvConfig) -> Layout:
    """The layout the env params select; a layout file must lie under layouts/ (a declared DVC dep)."""
    if cfg.name == "file" and cfg.layout_file:
        path = Path(cfg.layout_file)
        inside = Path(os.path.normpath(path)).parts[:1] == (LAYOUTS_DIR,)
        if path.is_absolute() or not inside:
            raise ConfigError(
                f"env.layout_file: must be a path under {LAYOUTS_DIR}/ (which dvc.yaml tracks), got {cfg.layout_file!r}"
            )
    return load_layout(cfg.name, cfg.layout_file)


def grid_shape(states_path: str) -> tuple[np.ndarray, int, int, int]:
    """(cells (S, 2), height, width, n_actions) from the truth stage's states table and its metadata."""
    states = read_parquet(states_path, ["state", "row", "col"])
    meta = read_parquet_metadata(states_path)
    try:
        height, width, n_actions = (int(meta[k]) for k in ("height", "width", "n_actions"))
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{states_path}: metadata lacks height, width or n_actions (rerun the truth stage)") from None
    if not np.array_equal(states["state"].to_numpy(), np.arange(len(states))):
        raise InputError(f"{states_path}: states must be numbered 0 .. S-1 in order")
    return states[["row", "col"]].to_numpy(), height, width, n_actions


def check_indices(values: np.ndarray, bound: int, what: str, path: str, other: str) -> None:
    """An InputError unless every value lies in [0, bound)."""
    if len(values) and (values.min() < 0 or values.max() >= bound):
        raise InputError(f"{path}: has {what} outside the {bound} that {other} describes")


def read_env(states_path: str, dynamics_path: str) -> tuple[Layout, TabularMDP]:
    """Layout and tabular model from the truth stage's tables."""
    states = read_parquet(states_path, ["state", "row", "col", "gamma_ext"])
    meta = read_parquet_metadata(states_path)
    try:
        layout = parse_layout(meta["layout"], source=str(states_path))
    except (KeyError, TypeError):
        raise InputError(f"{states_path}: metadata has no layout") from None
    if not np.array_equal(states[["row", "col"]].to_numpy(), layout.cells):
        raise InputError(f"{states_path}: state cells do not match the layout in its metadata")
    dyn = read_parquet(dynamics_path, ["state", "action", "next_state"])
    n_s, n_a = layout.n_states, int(dyn["action"].max()) + 1
    if len(dyn) != n_s * n_a:
        raise InputError(f"{dynamics_path}: {len(dyn)} rows, expected {n_s} states x {n_a} actions")
    next_state = np.zeros((n_s, n_a), dtype=np.int64)
    next_state[dyn["state"].to_numpy(), dyn["action"].to_numpy()] = dyn["next_state"].to_numpy()
    return layout, TabularMDP(next_state=next_state, gamma_ext=states["gamma_ext"].to_numpy(np.float64))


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
    """Run a stage's main; a UvfaError becomes one line on stderr and exit status 2."""
    try:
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
