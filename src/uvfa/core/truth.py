"""Ground truth Q*_g(s, a) for every goal, by value iteration (supplement A).

Bellman optimality for goal g, with s' = T(s, a) and the section 4 pseudo-reward and
pseudo-discount (the discount is that of the state the transition enters, as in
Equation 1's target r_g + gamma_g(s') max_a' Q(s', a', g)):

    Q*_g(s, a) = R_g(s, a, s') + gamma_g(s') max_a' Q*_g(s', a')

The same backup turns a state-value table V(s, g) into action values through the world's
deterministic model (:func:`lookahead_q`): the V(s, g) form of section 4.1 acts on
Q_hat(s, a, g) = R_g(s, a, T(s, a)) + gamma_g(T(s, a)) V_hat(T(s, a), g), as supplement D's
V(T_a(s), g) does with a model.
"""

from __future__ import annotations

import numpy as np

from uvfa.core.goals import pseudo_discount, pseudo_reward
from uvfa.core.mdp import TabularMDP


def goal_tables(mdp: TabularMDP, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pseudo-reward and next-state pseudo-discount for every goal, state and action.

    goals: (G,) goal indices (state indices where goals are states). Returns ``reward`` (G, S, A) =
    R_g(s, a, T(s, a)) and ``discount`` (G, S, A) = gamma_g(T(s, a)), with achieved(T(s, a)) = ``mdp.goal_of``.
    """
    goals = np.asarray(goals, dtype=np.int64)[:, None, None]
    nxt = mdp.goal_of(mdp.next_state)[None]
    reward = pseudo_reward(nxt, goals, mdp.gamma_ext[:, None][None])
    discount = pseudo_discount(nxt, goals, mdp.gamma_ext[mdp.next_state][None])
    return reward, discount


def _backup(reward: np.ndarray, discount: np.ndarray, v: np.ndarray, next_state: np.ndarray) -> np.ndarray:
    """R + gamma_g(s') v(s'), s' = T(s, a): reward, discount (G, S, A), v (G, S) -> (G, S, A)."""
    return reward + discount * np.take_along_axis(v, next_state.reshape(1, -1), axis=1).reshape(reward.shape)


def lookahead_q(v: np.ndarray, mdp: TabularMDP, goals: np.ndarray) -> np.ndarray:
    """Q_hat(s, a, g) = R_g(s, a, s') + gamma_g(s') V(s', g), s' = T(s, a) (section 4.1's V form, acted on
    through the model as in supplement D).

    v: (G, S), v[i, s] = V(s, goals[i]); goals: (G,). Returns (G, S, A) float64. With V = V* it is Q*.
    """
    v = np.asarray(v, dtype=np.float64)
    goals = np.asarray(goals, dtype=np.int64)
    if goals.ndim != 1:
        raise ValueError(f"goals must be 1-D goal indices, got shape {goals.shape}")
    if v.shape != (goals.size, mdp.n_states):
        raise ValueError(f"v must be (G, S) = ({goals.size}, {mdp.n_states}) for {goals.size} goals, got {v.shape}")
    reward, discount = goal_tables(mdp, goals)
    return _backup(reward, discount, v, mdp.next_state)


def value_iteration(
    mdp: TabularMDP,
    goals: np.ndarray,
    tol: float = 1e-12,
    max_iterations: int = 100000,
    block_entries: int = 1 << 24,
) -> np.ndarray:
    """Q*_g for each goal in ``goals`` (G,), iterated until the largest change is <= ``tol``.

    Returns (G, S, A) float64. Vectorised over goals, states and actions, in blocks of goals of at most
    ``block_entries`` (goal, state, action) entries (at least one goal), so the iteration's temporaries stay
    within a few such blocks whatever G; each block iterates until its own largest change is <= ``tol``.
    """
    goals = np.asarray(goals, dtype=np.int64)
    per_block = max(1, block_entries // max(1, mdp.n_states * mdp.n_actions))
    if len(goals) <= per_block:
        return _iterate(mdp, goals, tol, max_iterations)
    out = np.empty((len(goals), mdp.n_states, mdp.n_actions))
    for lo in range(0, len(goals), per_block):
        out[lo : lo + per_block] = _iterate(mdp, goals[lo : lo + per_block], tol, max_iterations)
    return out


def value_iteration_numpy(mdp: TabularMDP, goals: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """The straightforward version of :func:`value_iteration`: numpy's Jacobi sweeps over (G, S, A) arrays (about six
    passes a sweep), the truth stage's code before the compiled sweeps; kept for the tests and
    benchmarks/scale_io.py, which check the compiled sweeps against it bit for bit. Returns (G, S, A)."""
    reward, discount = goal_tables(mdp, goals)
    q = np.zeros_like(reward)
    while True:
        q_new = _backup(reward, discount, q.max(axis=2), mdp.next_state)
        delta = np.abs(q_new - q).max(initial=0.0)
        q = q_new
        if delta <= tol:
            return q


def _iterate(mdp: TabularMDP, goals: np.ndarray, tol: float, max_iterations: int) -> np.ndarray:
    from uvfa.core.vi_kernel import jacobi_sweeps  # numba loads only where Q* is computed

    reward, discount = (np.ascontiguousarray(x, dtype=np.float64) for x in goal_tables(mdp, goals))
    next_state = np.ascontiguousarray(mdp.next_state, dtype=np.int64)
    q, sweeps = jacobi_sweeps(reward, discount, next_state, float(tol), int(max_iterations))
    if sweeps >= 0:
        return q
    raise RuntimeError(f"value iteration did not converge to {tol} in {max_iterations} iterations")
