"""Ground truth Q*_g(s, a) for every goal, by value iteration (supplement A).

Bellman optimality for goal g, with s' = T(s, a) and the section 4 pseudo-reward and
pseudo-discount (the discount is that of the state the transition enters, as in
Equation 1's target r_g + gamma_g(s') max_a' Q(s', a', g)):

    Q*_g(s, a) = R_g(s, a, s') + gamma_g(s') max_a' Q*_g(s', a')
"""

from __future__ import annotations

import numpy as np

from uvfa.core.goals import pseudo_discount, pseudo_reward
from uvfa.core.mdp import TabularMDP


def goal_tables(mdp: TabularMDP, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pseudo-reward and next-state pseudo-discount for every goal, state and action.

    goals: (G,) state indices. Returns ``reward`` (G, S, A) = R_g(s, a, T(s, a)) and
    ``discount`` (G, S, A) = gamma_g(T(s, a)).
    """
    goals = np.asarray(goals, dtype=np.int64)[:, None, None]
    nxt = mdp.next_state[None]
    reward = pseudo_reward(nxt, goals, mdp.gamma_ext[:, None][None])
    discount = pseudo_discount(nxt, goals, mdp.gamma_ext[mdp.next_state][None])
    return reward, discount


def value_iteration(mdp: TabularMDP, goals: np.ndarray, tol: float = 1e-12, max_iterations: int = 100000) -> np.ndarray:
    """Q*_g for each goal in ``goals`` (G,), iterated until the largest change is <= ``tol``.

    Returns (G, S, A) float64. Vectorised over goals, states and actions.
    """
    reward, discount = goal_tables(mdp, goals)
    q = np.zeros_like(reward)
    for _ in range(max_iterations):
        v = q.max(axis=2)  # (G, S)
        q_new = reward + discount * np.take_along_axis(v, mdp.next_state.reshape(1, -1), axis=1).reshape(q.shape)
        delta = np.abs(q_new - q).max(initial=0.0)
        q = q_new
        if delta <= tol:
            return q
    raise RuntimeError(f"value iteration did not converge to {tol} in {max_iterations} iterations")
