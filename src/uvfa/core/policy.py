"""Policy quality (section 4 and supplement A).

The soft-max policy of Q(s, a, g) at temperature tau is evaluated exactly on the
goal's MDP, its expected discounted pseudo-return averaged over start states other
than the goal's (those that do not achieve it: achieved(s) != g; s != g where goals are states), and normalised so that the soft-max policy of Q* scores 1 and the
uniform random policy 0; per goal, then the mean over goals.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sparse
import scipy.sparse.linalg as sparse_linalg

from uvfa.core.mdp import TabularMDP
from uvfa.core.truth import goal_tables

#: evaluate_policy's ``method="auto"``: the dense solve up to this many states, the sparse one above. The two
#: cross near 100-150 states (16 goals: 3.1 vs 10.7 ms at 64 states, 35 vs 22 ms at 144, 98 vs 42 ms at 256);
#: 160 keeps every world of the paper's figures (at most 159 states) on the dense solve that produced the
#: recorded results, bit for bit, at most 1.6x off the sparse one there.
DENSE_MAX_STATES = 160
#: the sparse solve factorises goals in blocks of at most this many (goal, state, action) entries
SPARSE_BLOCK_ENTRIES = 1 << 24
METHODS = ("auto", "dense", "sparse")


def softmax_policy(q: np.ndarray, tau: float) -> np.ndarray:
    """pi(a | s, g) proportional to exp(Q(s, a, g) / tau). q: (..., A); returns the same shape."""
    if not tau > 0:
        raise ValueError(f"tau must be > 0, got {tau}")
    z = (q - q.max(axis=-1, keepdims=True)) / tau
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def greedy_policy(q: np.ndarray, atol: float = 1e-12) -> np.ndarray:
    """The greedy policy of Q with ties split evenly: pi(a | s, g) = 1 / k for the k actions whose Q(s, a, g) is
    within ``atol`` of max_a Q(s, a, g), 0 for the others (``atol`` absorbs the rounding of equal values, such as
    Q*'s two equally short paths). q: (..., A); returns the same shape. Scale-free: the same policy for c Q, c > 0,
    up to ``atol``."""
    q = np.asarray(q, dtype=np.float64)
    if not atol >= 0:
        raise ValueError(f"atol must be >= 0, got {atol}")
    best = q >= q.max(axis=-1, keepdims=True) - atol
    return best / best.sum(axis=-1, keepdims=True)


def evaluate_policy(mdp: TabularMDP, goals: np.ndarray, pi: np.ndarray, method: str = "auto") -> np.ndarray:
    """Exact value v_pi,g(s) of a stochastic policy for each goal.

    pi: (G, S, A), pi[i, s, a] = pi(a | s, goals[i]). Solves, per goal, the linear system
    (I - P) v = r with P[s, s'] = sum_a pi(a|s) gamma_g(s') [T(s, a) = s'] and
    r[s] = sum_a pi(a|s) R_g(s, a, T(s, a)). Returns (G, S).

    P has at most A entries a row, written by scatter (never an (S, A, S) one-hot). method: ``dense`` solves
    each goal's (S, S) system with LAPACK (G S^2 floats); ``sparse`` factorises a block-diagonal sparse matrix
    of many goals at once with SuperLU (memory about G S A plus the factors' fill); ``auto`` is dense up to
    :data:`DENSE_MAX_STATES` states (the small worlds) and sparse above. Both are direct solves: no
    tolerance, the same values to rounding.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    goals = np.asarray(goals, dtype=np.int64)
    n_states, n_actions = mdp.n_states, mdp.n_actions
    if pi.shape != (len(goals), n_states, n_actions):
        raise ValueError(f"pi must be (G, S, A) = ({len(goals)}, {n_states}, {n_actions}), got {pi.shape}")
    reward, discount = goal_tables(mdp, goals)
    weight = pi * discount  # (G, S, A): P's entries before duplicates (two actions to one s') are summed
    r = (pi * reward).sum(axis=2)
    if method == "dense" or (method == "auto" and n_states <= DENSE_MAX_STATES):
        lhs = np.zeros((len(goals), n_states, n_states))
        g, s = np.ogrid[: len(goals), :n_states]
        for a in range(n_actions):  # within one action each (s, T(s, a)) is one entry: no index repeats
            lhs[g, s, mdp.next_state[None, :, a]] -= weight[:, :, a]
        lhs[:, np.arange(n_states), np.arange(n_states)] += 1.0
        return np.linalg.solve(lhs, r[..., None])[..., 0]
    out = np.empty((len(goals), n_states))
    block = max(1, SPARSE_BLOCK_ENTRIES // (n_states * n_actions))
    for lo in range(0, len(goals), block):
        hi = min(lo + block, len(goals))
        k = hi - lo
        rows = np.repeat(np.arange(k * n_states), n_actions)
        cols = (np.arange(k)[:, None, None] * n_states + mdp.next_state[None]).ravel()
        p = sparse.csc_matrix((weight[lo:hi].ravel(), (rows, cols)), shape=(k * n_states, k * n_states))
        lhs = sparse.identity(k * n_states, format="csc") - p  # block-diagonal: SuperLU factorises each block
        out[lo:hi] = sparse_linalg.spsolve(lhs, r[lo:hi].ravel()).reshape(k, n_states)
    return out


def _mean_over_starts(v: np.ndarray, goals: np.ndarray, achieved: np.ndarray | None = None) -> np.ndarray:
    """(G,) mean of v (G, S) over the start states that do not achieve each goal (achieved: (S,); None: goals are
    states, the starts are the states other than the goal)."""
    if achieved is None:
        others = np.ones_like(v, dtype=bool)
        others[np.arange(len(goals)), goals] = False
    else:
        others = np.asarray(achieved)[None, :] != np.asarray(goals)[:, None]
    return (v * others).sum(axis=1) / np.maximum(others.sum(axis=1), 1)


def mean_return(mdp: TabularMDP, goals: np.ndarray, pi: np.ndarray) -> np.ndarray:
    """Expected return of ``pi`` per goal, averaged over start states that do not achieve the goal. (G,)"""
    goals = np.asarray(goals, dtype=np.int64)
    return _mean_over_starts(evaluate_policy(mdp, goals, pi), goals, mdp.achieved)


def policy_values(
    q_hat: np.ndarray, q_star: np.ndarray, mdp: TabularMDP, goals: np.ndarray, tau: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(v_hat, v_star, v_rand), each (G, S): the exact values of the soft-max policies of ``q_hat`` and ``q_star``
    (G, S, A) at temperature ``tau`` and of the uniform random policy, per goal and start state (supplement A).
    The three solves behind :func:`policy_quality`, for callers that score several subsets of start states."""
    if q_hat.shape != q_star.shape:
        raise ValueError(f"q_hat {q_hat.shape} and q_star {q_star.shape} must have the same shape")
    goals = np.asarray(goals, dtype=np.int64)
    uniform = np.full_like(q_star, 1.0 / q_star.shape[-1])
    v_hat = evaluate_policy(mdp, goals, softmax_policy(q_hat, tau))
    v_star = evaluate_policy(mdp, goals, softmax_policy(q_star, tau))
    return v_hat, v_star, evaluate_policy(mdp, goals, uniform)


def quality_of_values(
    v_hat: np.ndarray, v_star: np.ndarray, v_rand: np.ndarray, goals: np.ndarray, achieved: np.ndarray | None = None
) -> np.ndarray:
    """Per-goal policy quality (G,) from :func:`policy_values`: (J_hat - J_rand) / (J_star - J_rand), J the mean over
    start states that do not achieve the goal (achieved: the MDP's (S,) achieved goals, None where goals are
    states); NaN where the denominator is 0."""
    goals = np.asarray(goals, dtype=np.int64)
    j_hat, j_star, j_rand = (_mean_over_starts(v, goals, achieved) for v in (v_hat, v_star, v_rand))
    denom = j_star - j_rand
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(denom != 0, (j_hat - j_rand) / denom, np.nan)


def greedy_policy_quality(
    q_hat: np.ndarray, q_star: np.ndarray, mdp: TabularMDP, goals: np.ndarray, tau: float
) -> np.ndarray:
    """Greedy policy quality per goal (G,): supplement A's normalisation with the soft-max policy of ``q_hat``
    replaced by its greedy one (:func:`greedy_policy`), (J(greedy q_hat) - J(uniform)) / (J(softmax_tau q_star) -
    J(uniform)). Unlike :func:`policy_quality` it does not depend on the scale of ``q_hat``; the greedy policy of
    Q* itself scores above 1 wherever the soft-max policy of Q* at ``tau`` is not greedy. NaN where the denominator
    is 0."""
    if q_hat.shape != q_star.shape:
        raise ValueError(f"q_hat {q_hat.shape} and q_star {q_star.shape} must have the same shape")
    goals = np.asarray(goals, dtype=np.int64)
    uniform = np.full_like(q_star, 1.0 / q_star.shape[-1])
    v_hat = evaluate_policy(mdp, goals, greedy_policy(q_hat))
    v_star = evaluate_policy(mdp, goals, softmax_policy(q_star, tau))
    return quality_of_values(v_hat, v_star, evaluate_policy(mdp, goals, uniform), goals, mdp.achieved)


def policy_quality(q_hat: np.ndarray, q_star: np.ndarray, mdp: TabularMDP, goals: np.ndarray, tau: float) -> np.ndarray:
    """Normalised policy quality of ``q_hat`` per goal (supplement A).

    q_hat, q_star: (G, S, A) values for ``goals`` (G,). Returns (G,):
    (J(softmax q_hat) - J(uniform)) / (J(softmax q_star) - J(uniform)), with J the mean
    return over start states that do not achieve the goal. NaN where the denominator is 0
    (a goal no policy can tell apart from random).
    """
    return quality_of_values(*policy_values(q_hat, q_star, mdp, goals, tau), goals, mdp.achieved)
