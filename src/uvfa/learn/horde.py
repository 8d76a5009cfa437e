"""A Horde of tabular Q-learning demons, one per training goal, learned off-policy (Algorithm 1, lines 6-10).

Each update picks a random transition t of the history and a random training goal g
(lines 7-8) and moves Q_g(s_t, a_t) toward the Q-learning target (line 9)

    R_g(s_t, a_t, s_{t+1}) + gamma_g(s_{t+1}) max_a' Q_g(s_{t+1}, a')

with the pseudo-reward and pseudo-discount of section 4 (:func:`uvfa.learn.td.q_learning_target`,
the target of every TD learner here). Demons never read each other's values, so updates of
different goals commute: :func:`train_horde` applies the draws goal-parallel, one round per
position in each goal's own sequence of draws, which gives exactly the result of the sequential
loop :func:`train_horde_loop` on the same draws.
"""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from uvfa.core.errors import ConfigError
from uvfa.core.goals import pseudo_discount, pseudo_reward
from uvfa.data.experience import History
from uvfa.learn.td import q_learning_target

#: Draws processed per chunk, bounding memory for any number of updates b2.
CHUNK = 1 << 20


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


def draw_updates(
    n_transitions: int, n_goals: int, updates: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Lines 7-8 for every update at once: (b2,) transition indices and (b2,) goal indices (into G_T)."""
    return rng.integers(n_transitions, size=updates), rng.integers(n_goals, size=updates)


def _targets_inputs(history: History, goals: np.ndarray):
    return history.state, history.action, history.next_state, history.discount, history.state_discount


def train_horde(
    history: History,
    goals: np.ndarray,
    n_states: int,
    n_actions: int,
    lr: float,
    t_draws: np.ndarray,
    g_draws: np.ndarray,
    progress: bool | None = None,
) -> np.ndarray:
    """Train one tabular demon per goal on the given draws, goal-parallel.

    goals: (G,) training goal states; t_draws, g_draws: (b2,) transition and goal-index draws.
    Returns Q: (G, S, A), initialised to 0. Equal, entry for entry, to :func:`train_horde_loop`.
    """
    s_all, a_all, sn_all, disc_all, gstart_all = _targets_inputs(history, goals)
    q = np.zeros((len(goals), n_states, n_actions))
    rows = np.arange(len(goals))
    n = len(t_draws)
    with tqdm(
        total=n, desc="horde", unit="upd", disable=None if progress is None else not progress, mininterval=1.0
    ) as bar:
        for lo in range(0, n, CHUNK):
            t_c, g_c = t_draws[lo : lo + CHUNK], g_draws[lo : lo + CHUNK]
            # Lay the chunk's draws out as a (K, G) table: column g holds goal g's draws in order.
            order = np.argsort(g_c, kind="stable")
            counts = np.bincount(g_c, minlength=len(goals))
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
            g_sorted = g_c[order]
            position = np.arange(len(g_c)) - starts[g_sorted]
            k_max = int(counts.max(initial=0))
            table = np.full((k_max, len(goals)), -1, dtype=np.int64)
            table[position, g_sorted] = t_c[order]
            active = table >= 0
            t_tab = np.where(active, table, 0)
            # Everything that does not depend on Q, computed for the whole table at once.
            s_tab, a_tab, sn_tab = s_all[t_tab], a_all[t_tab], sn_all[t_tab]
            goal_states = goals[None, :]
            r_tab = pseudo_reward(sn_tab, goal_states, gstart_all[t_tab])
            d_tab = pseudo_discount(sn_tab, goal_states, disc_all[t_tab])
            alpha_tab = np.where(active, lr, 0.0)
            for k in range(k_max):
                s, a, sn = s_tab[k], a_tab[k], sn_tab[k]
                target = q_learning_target(q[rows, sn], r_tab[k], d_tab[k], validate=k == 0)  # (G,), line 9
                old = q[rows, s, a]
                q[rows, s, a] = old + alpha_tab[k] * (target - old)
            bar.update(len(t_c))
    return q


def train_horde_loop(
    history: History,
    goals: np.ndarray,
    n_states: int,
    n_actions: int,
    lr: float,
    t_draws: np.ndarray,
    g_draws: np.ndarray,
) -> np.ndarray:
    """The straightforward version of lines 6-10: one Python iteration per update. Returns (G, S, A)."""
    s_all, a_all, sn_all, disc_all, gstart_all = _targets_inputs(history, goals)
    sn_draws, goal_draws = sn_all[t_draws], goals[g_draws]
    reward = pseudo_reward(sn_draws, goal_draws, gstart_all[t_draws])  # (b2,) r_g of each update
    discount = pseudo_discount(sn_draws, goal_draws, disc_all[t_draws])  # (b2,) gamma_g(s_{t+1})
    q = np.zeros((len(goals), n_states, n_actions))
    for i, (t, gi) in enumerate(zip(t_draws.tolist(), g_draws.tolist())):
        s, a, sn = s_all[t], a_all[t], sn_all[t]
        target = q_learning_target(q[gi, sn], reward[i], discount[i], validate=i == 0)  # line 9
        old = q[gi, s, a]
        q[gi, s, a] = old + lr * (target - old)
    return q
