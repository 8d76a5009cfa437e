"""The data matrix seeded by the Horde (Algorithm 1, lines 11-16): M[t, g] = Q_g(s_t, a_t)."""

from __future__ import annotations

import numpy as np


def value_matrix(q: np.ndarray, state: np.ndarray, action: np.ndarray) -> np.ndarray:
    """M[t, g] = Q_g(s_t, a_t) for every transition t and every training goal g.

    q: (G, S, A) demon values; state, action: (T,) of the history. Returns (T, G).
    """
    return q[:, state, action].T.copy()


def to_long(matrix: np.ndarray, t: np.ndarray, state: np.ndarray, action: np.ndarray, goals: np.ndarray) -> dict:
    """Long form of M, one row per (t, goal), ordered by t then goal: columns t, state, action, goal, value."""
    n_t, n_g = matrix.shape
    return {
        "t": np.repeat(t, n_g),
        "state": np.repeat(state, n_g),
        "action": np.repeat(action, n_g),
        "goal": np.tile(goals, n_t),
        "value": matrix.reshape(-1),
    }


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
