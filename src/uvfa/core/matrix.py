"""Data matrices of state (or state-action) rows by goal columns (section 3.1).

The Horde's (Algorithm 1, lines 11-16): M[t, g] = Q_g(s_t, a_t) over transitions t (:func:`value_matrix`). The
ground truth's (section 4.1): one row per state (form V) or per state-action pair (s, a), row index s * A + a
(form Q), one column per goal (:func:`data_matrix`); a boolean mask marks the observed entries (the "sparsity" is
the fraction that is unobserved, :func:`observation_mask`).
"""

from __future__ import annotations

import numpy as np

from uvfa.core.errors import ConfigError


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


def q_matrix(q: np.ndarray) -> np.ndarray:
    """(G, S, A) values as the (S * A, G) data matrix, row s * A + a."""
    g, s, a = q.shape
    return q.reshape(g, s * a).T.copy()


def q_from_matrix(matrix: np.ndarray, n_states: int, n_actions: int) -> np.ndarray:
    """Inverse of :func:`q_matrix`: (S * A, G) -> (G, S, A)."""
    return matrix.T.reshape(-1, n_states, n_actions).copy()


def data_matrix(q_star: np.ndarray, goals: np.ndarray, form: str) -> np.ndarray:
    """The ground truth's data matrix of ``goals``' columns (stage 1 of two-stage training, section 3.1, and the
    matrix tabular completion fills, section 4.1): M[s, j] = V*_{goals[j]}(s) (S, G) in form V (section 4.1's matrix
    of (s, g) pairs), M[s * A + a, j] = Q*_{goals[j]}(s, a) (S * A, G) in form Q. q_star: (G_all, S, A)."""
    if form == "V":
        return q_star[goals].max(axis=2).T.copy()
    if form == "Q":
        return q_matrix(q_star[goals])
    raise ValueError(f"form must be one of V, Q, got {form!r}")


def observation_mask(
    shape: tuple[int, int], sparsity: float, rng: np.random.Generator, param: str = "sparsity"
) -> np.ndarray:
    """Hide exactly round(sparsity * size) entries, drawn uniformly; True = observed.

    A draw that leaves some row or column with no observed entry is refused (ConfigError naming
    ``param``): such a row or column cannot be completed by any factorisation.
    """
    if not 0.0 <= sparsity < 1.0:
        raise ConfigError(f"{param}: must lie in [0, 1), got {sparsity}")
    size = shape[0] * shape[1]
    n_hidden = int(round(sparsity * size))
    mask = np.ones(size, dtype=bool)
    mask[rng.permutation(size)[:n_hidden]] = False
    mask = mask.reshape(shape)
    empty_rows = np.flatnonzero(~mask.any(axis=1))
    empty_cols = np.flatnonzero(~mask.any(axis=0))
    if len(empty_rows) or len(empty_cols):
        where = f"row {empty_rows[0]}" if len(empty_rows) else f"column {empty_cols[0]}"
        raise ConfigError(
            f"{param}: {sparsity} hides every entry of {where} of the {shape[0]} x {shape[1]} matrix; "
            "lower the sparsity or change the seed"
        )
    return mask


#: how often a mask is redrawn when a draw leaves a row or column of M with no observed entry
MASK_DRAWS = 100


def draw_mask(shape: tuple[int, int], sparsity: float, seed: int, param: str) -> np.ndarray:
    """Hide round(sparsity * size) entries uniformly (:func:`observation_mask`, True = observed),
    redrawn from the same seeded stream while a draw leaves a row or column with no observed entry (at most
    :data:`MASK_DRAWS` draws; the first draw is the seed's plain draw). So the mask is uniform among the masks that
    observe every row and column; ConfigError naming ``param`` if none is found."""
    rng = np.random.default_rng(seed)
    for _ in range(MASK_DRAWS):
        try:
            return observation_mask(shape, sparsity, rng, param=param)
        except ConfigError as exc:
            error = exc
    raise ConfigError(f"{error} (in {MASK_DRAWS} draws)")
