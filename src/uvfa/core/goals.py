"""Goals as sets of states: pseudo-reward and pseudo-discount (section 4 of the paper).

Each state s achieves one goal, achieved(s) (uvfa.core.mdp.TabularMDP.achieved); a goal g is the set of states
that achieve it. The paper's gridworlds are the special case achieved(s) = s (a goal is a state, section 4); its
Ms Pacman goals are pellet positions, each a set of states (section 5.2).

    R_g(s, a, s') = 1 if achieved(s') = g and gamma_ext(s) != 0, else 0
    gamma_g(s)    = 0 if achieved(s) = g, else gamma_ext(s)

The functions take achieved goals (a state index where goals are states). All broadcast over their arguments.
"""

from __future__ import annotations

import numpy as np

from uvfa.core.errors import ConfigError


def pseudo_reward(next_achieved: np.ndarray, goal: np.ndarray, gamma_ext_state) -> np.ndarray:
    """R_g(s, a, s') of section 4.

    next_achieved: achieved(s'), int array (s' itself where goals are states); goal: g, int array broadcastable
    with it; gamma_ext_state: gamma_ext(s) of the state the transition leaves, broadcastable.
    Returns float64 of the broadcast shape: 1.0 where achieved(s') == g and gamma_ext(s) != 0.
    """
    hit = (np.asarray(next_achieved) == np.asarray(goal)) & (np.asarray(gamma_ext_state) != 0)
    return hit.astype(np.float64)


def pseudo_discount(achieved: np.ndarray, goal: np.ndarray, gamma_ext_state) -> np.ndarray:
    """gamma_g(s) of section 4: 0 where achieved(s) == g, else gamma_ext(s). float64 of the broadcast shape."""
    at_goal = np.asarray(achieved) == np.asarray(goal)
    return np.where(at_goal, 0.0, np.asarray(gamma_ext_state, dtype=np.float64))


# --- splits of the goals into training and test goals (sections 4.2, 5.1) ---------------------------------------


def split_goals(
    n_states: int, train_fraction: float, rng: np.random.Generator, param: str = "horde.train_goal_fraction"
) -> tuple[np.ndarray, np.ndarray]:
    """Seeded split of the states into training goals G_T and test goals.

    round(train_fraction * n_states) training goals. Returns (train, test), each sorted (k,) int;
    a fraction that leaves no training or no test goal is a ConfigError naming ``param``.
    """
    n_train = int(round(train_fraction * n_states))
    if not 1 <= n_train <= n_states - 1:
        raise ConfigError(
            f"{param}: {train_fraction} of {n_states} states gives {n_train} training goals; "
            f"it must leave at least one training and one test goal"
        )
    perm = rng.permutation(n_states)
    return np.sort(perm[:n_train]), np.sort(perm[n_train:])


def split_candidates(candidates: np.ndarray, fraction: float, seed: int, param: str) -> tuple[np.ndarray, np.ndarray]:
    """Training goals a seeded random ``fraction`` of the candidate goals (:func:`split_goals` with
    default_rng(seed)), the rest test goals; (train, test) goal indices, each sorted. With every state a
    candidate this is exactly split_goals' split of the states."""
    train, test = split_goals(len(candidates), fraction, np.random.default_rng(seed), param=param)
    return candidates[train], candidates[test]


def disjoint_goals(
    candidates: np.ndarray, n_train: int, n_test: int, rng: np.random.Generator, param: str
) -> tuple[np.ndarray, np.ndarray]:
    """Disjoint training goals (n_train,) and test goals (n_test,) drawn from ``candidates`` by one permutation
    (section 5.1's 12 demons and 25 unseen goals), each sorted; a ConfigError naming ``param`` if there are fewer
    candidates than n_train + n_test."""
    if n_train + n_test > len(candidates):
        raise ConfigError(
            f"{param}: {n_train} training and {n_test} test goals exceed the {len(candidates)} candidate goals"
        )
    pick = rng.permutation(candidates)
    return np.sort(pick[:n_train]), np.sort(pick[n_train : n_train + n_test])


def split_by_room(room: np.ndarray, test_room: int, param: str = "test_room") -> tuple[np.ndarray, np.ndarray]:
    """Training goals: every state outside room ``test_room`` (doorways, room -1, included); test goals: that room.
    ``room``: (S,) int, each state's room (uvfa.envs.gridworld.rooms).

    For four-rooms, rooms are 0 top-left, 1 top-right, 2 bottom-left, 3 bottom-right (section 4.3
    trains on three rooms and tests on the fourth).
    """
    room = np.asarray(room, dtype=np.int64)
    n_rooms = int(room.max()) + 1
    if not 0 <= test_room < n_rooms:
        raise ConfigError(f"{param}: must be a room index in [0, {n_rooms}), got {test_room}")
    test = np.flatnonzero(room == test_room)
    train = np.flatnonzero(room != test_room)
    return train, test
