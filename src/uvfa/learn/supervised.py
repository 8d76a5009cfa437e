"""Supervised UVFA data (section 4): ground-truth matrices, hidden entries, goal splits.

The data matrix has one row per state-action pair (s, a), row index s * A + a, and one
column per goal, M[(s, a), g] = Q*_g(s, a); a boolean mask marks the observed entries
(section 4.1: the "sparsity" is the fraction of entries that are unobserved).
"""

from __future__ import annotations

import numpy as np

from uvfa.core.errors import ConfigError
from uvfa.envs.gridworld import Layout


def q_matrix(q: np.ndarray) -> np.ndarray:
    """(G, S, A) values as the (S * A, G) data matrix, row s * A + a."""
    g, s, a = q.shape
    return q.reshape(g, s * a).T.copy()


def q_from_matrix(matrix: np.ndarray, n_states: int, n_actions: int) -> np.ndarray:
    """Inverse of :func:`q_matrix`: (S * A, G) -> (G, S, A)."""
    return matrix.T.reshape(-1, n_states, n_actions).copy()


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


def doorways(layout: Layout) -> np.ndarray:
    """(S,) bool: free cells walled on both sides along one axis (left and right, or above and below)."""
    walls = np.pad(layout.walls, 1, constant_values=True)
    r, c = layout.cells[:, 0] + 1, layout.cells[:, 1] + 1
    return (walls[r, c - 1] & walls[r, c + 1]) | (walls[r - 1, c] & walls[r + 1, c])


def rooms(layout: Layout) -> np.ndarray:
    """(S,) int room of each state: connected components of the free cells once doorways are removed,
    numbered in row-major order of their first cell; -1 on doorways."""
    door = doorways(layout)
    index = layout.state_index()
    room = np.full(layout.n_states, -1, dtype=np.int64)
    next_room = 0
    for start in range(layout.n_states):
        if door[start] or room[start] >= 0:
            continue
        room[start] = next_room
        stack = [start]
        while stack:
            s = stack.pop()
            row, col = layout.cells[s]
            for dr, dc in ((-1, 0), (0, 1), (1, 0), (0, -1)):
                rr, cc = row + dr, col + dc
                if 0 <= rr < layout.height and 0 <= cc < layout.width:
                    n = index[rr, cc]
                    if n >= 0 and not door[n] and room[n] < 0:
                        room[n] = next_room
                        stack.append(n)
        next_room += 1
    return room


def split_by_room(layout: Layout, test_room: int, param: str = "test_room") -> tuple[np.ndarray, np.ndarray]:
    """Training goals: every state outside room ``test_room`` (doorways included); test goals: that room.

    For four-rooms, rooms are 0 top-left, 1 top-right, 2 bottom-left, 3 bottom-right (section 4.3
    trains on three rooms and tests on the fourth).
    """
    room = rooms(layout)
    n_rooms = int(room.max()) + 1
    if not 0 <= test_room < n_rooms:
        raise ConfigError(f"{param}: must be a room index in [0, {n_rooms}), got {test_room}")
    test = np.flatnonzero(room == test_room)
    train = np.flatnonzero(room != test_room)
    return train, test
