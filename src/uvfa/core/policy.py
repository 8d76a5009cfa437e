"""Policy quality (section 4 and supplement A).

The soft-max policy of Q(s, a, g) at temperature tau is evaluated exactly on the
goal's MDP, its expected discounted pseudo-return averaged over start states other
than the goal, and normalised so that the soft-max policy of Q* scores 1 and the
uniform random policy 0; per goal, then the mean over goals.
"""

from __future__ import annotations

import numpy as np

from uvfa.core.mdp import TabularMDP
from uvfa.core.truth import goal_tables


def softmax_policy(q: np.ndarray, tau: float) -> np.ndarray:
    """pi(a | s, g) proportional to exp(Q(s, a, g) / tau). q: (..., A); returns the same shape."""
    if not tau > 0:
        raise ValueError(f"tau must be > 0, got {tau}")
    z = (q - q.max(axis=-1, keepdims=True)) / tau
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def evaluate_policy(mdp: TabularMDP, goals: np.ndarray, pi: np.ndarray) -> np.ndarray:
    """Exact value v_pi,g(s) of a stochastic policy for each goal.

    pi: (G, S, A), pi[i, s, a] = pi(a | s, goals[i]). Solves, per goal, the linear system
    (I - P) v = r with P[s, s'] = sum_a pi(a|s) gamma_g(s') [T(s, a) = s'] and
    r[s] = sum_a pi(a|s) R_g(s, a, T(s, a)). Returns (G, S).
    """
    reward, discount = goal_tables(mdp, goals)
    n_states = mdp.n_states
    onehot = np.eye(n_states)[mdp.next_state]  # (S, A, S)
    p = np.einsum("gsa,sat->gst", pi * discount, onehot)
    r = (pi * reward).sum(axis=2)
    lhs = np.eye(n_states)[None] - p
    return np.linalg.solve(lhs, r[..., None])[..., 0]


def mean_return(mdp: TabularMDP, goals: np.ndarray, pi: np.ndarray) -> np.ndarray:
    """Expected return of ``pi`` per goal, averaged over start states other than the goal. (G,)"""
    goals = np.asarray(goals, dtype=np.int64)
    v = evaluate_policy(mdp, goals, pi)
    others = np.ones_like(v, dtype=bool)
    others[np.arange(len(goals)), goals] = False
    return (v * others).sum(axis=1) / np.maximum(others.sum(axis=1), 1)


def policy_quality(q_hat: np.ndarray, q_star: np.ndarray, mdp: TabularMDP, goals: np.ndarray, tau: float) -> np.ndarray:
    """Normalised policy quality of ``q_hat`` per goal (supplement A).

    q_hat, q_star: (G, S, A) values for ``goals`` (G,). Returns (G,):
    (J(softmax q_hat) - J(uniform)) / (J(softmax q_star) - J(uniform)), with J the mean
    return over start states other than the goal. NaN where the denominator is 0
    (a goal no policy can tell apart from random).
    """
    if q_hat.shape != q_star.shape:
        raise ValueError(f"q_hat {q_hat.shape} and q_star {q_star.shape} must have the same shape")
    uniform = np.full_like(q_star, 1.0 / q_star.shape[-1])
    j_hat = mean_return(mdp, goals, softmax_policy(q_hat, tau))
    j_star = mean_return(mdp, goals, softmax_policy(q_star, tau))
    j_rand = mean_return(mdp, goals, uniform)
    denom = j_star - j_rand
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(denom != 0, (j_hat - j_rand) / denom, np.nan)
