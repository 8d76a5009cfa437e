"""The data matrix seeded by the Horde (Algorithm 1, lines 11-16): M[t, g] = Q_g(s_t, a_t)."""

from __future__ import annotations

import numpy as np


def value_matrix(q: np.ndarray, state: np.ndarray, action: np.ndarray) -> np.ndarray:
    """M[t, g] = Q_g(s_t, a_t) for every transition t and every training goal g.

    q: (G, S, A) demon values; state, action: (T,) of the history. Returns (T, G).
    """
    return q[:, state, action].T.copy()


def distinct_rows(state: np.ndarray, action: np.ndarray, n_actions: int) -> tuple[np.ndarray, np.ndarray]:
    """The distinct (s_t, a_t) pairs of a history, in the order they first occur (``matrix.rows: distinct``).

    state, action: (T,) ints, actions in [0, n_actions). Returns (first, count), each (K,) int64: ``first[k]`` the
    position of pair k's first transition (increasing), ``count[k]`` how many transitions hold it (sum T).
    """
    state, action = np.asarray(state), np.asarray(action)
    if state.ndim != 1 or state.shape != action.shape:
        raise ValueError(f"state and action must be (T,) of one length, got {state.shape} and {action.shape}")
    if len(action) and (action.min() < 0 or action.max() >= n_actions):
        raise ValueError(f"actions must lie in [0, {n_actions})")
    key = state.astype(np.int64) * n_actions + action
    _, first, count = np.unique(key, return_index=True, return_counts=True)
    order = np.argsort(first, kind="stable")
    return first[order].astype(np.int64), count[order].astype(np.int64)


def to_long(
    matrix: np.ndarray,
    t: np.ndarray,
    state: np.ndarray,
    action: np.ndarray,
    goals: np.ndarray,
    count: np.ndarray | None = None,
) -> dict:
    """Long form of M, one row per (t, goal), ordered by t then goal: columns t, state, action, goal, value
    (and count, the transitions a row stands for, when ``count`` (T,) is given)."""
    n_t, n_g = matrix.shape
    out = {
        "t": np.repeat(t, n_g),
        "state": np.repeat(state, n_g),
        "action": np.repeat(action, n_g),
        "goal": np.tile(goals, n_t),
        "value": matrix.reshape(-1),
    }
    if count is not None:
        out["count"] = np.repeat(count, n_g)
    return out


def from_long(t: np.ndarray, goal: np.ndarray, value: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`to_long`: (matrix (T, G), t values (T,), goals (G,)); every (t, goal) must appear once."""
    t_values, t_index = np.unique(t, return_inverse=True)
    goals, g_index = np.unique(goal, return_inverse=True)
    if len(value) != len(t_values) * len(goals):
        raise ValueError(f"{len(value)} entries do not fill a {len(t_values)} x {len(goals)} matrix")
    matrix = np.full((len(t_values), len(goals)), np.nan)
    matrix[t_index, g_index] = value
    if np.isnan(matrix).any():
        raise ValueError("some (t, goal) entries are missing or repeated")
    return matrix, t_values, goals
