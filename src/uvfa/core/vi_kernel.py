"""Value iteration's sweeps as one compiled loop (numba, ``cache=True``): uvfa.core.truth.value_iteration.

The arithmetic is numpy's block Jacobi iteration entry for entry (q_new = R + gamma_g(s') * max_a' q(s', a'), the
largest |q_new - q| of the block against ``tol``), so Q* is the same to the last bit; the loop makes one pass per
sweep without temporaries, where numpy makes about six (at 10^4 states and 300 goals a sweep is 1.2 x 10^7
entries, and Q* needs about 260 sweeps at gamma 0.9 and tol 1e-12).
"""

from __future__ import annotations

import numba
import numpy as np

from uvfa.core import jit_cache  # noqa: F401  (numba's cache locator, named by NUMBA_CACHE_LOCATOR_CLASSES)

__all__ = ["jacobi_sweeps"]


@numba.njit(cache=True, error_model="numpy")
def jacobi_sweeps(reward, discount, next_state, tol, max_iterations):  # pragma: no cover - compiled
    """Iterate q <- reward + discount * max_a q[:, next_state] from q = 0 until the largest change is <= tol.

    reward, discount: (G, S, A) float64; next_state: (S, A) int64. Returns (q (G, S, A), sweeps made), sweeps -1
    if ``max_iterations`` sweeps did not converge.
    """
    n_goals, n_states, n_actions = reward.shape
    q = np.zeros_like(reward)
    q_new = np.empty_like(reward)
    v = np.empty(n_states)
    for sweep in range(max_iterations):
        delta = 0.0
        for g in range(n_goals):
            for s in range(n_states):
                best = q[g, s, 0]
                for a in range(1, n_actions):
                    if q[g, s, a] > best:
                        best = q[g, s, a]
                v[s] = best
            for s in range(n_states):
                for a in range(n_actions):
                    x = reward[g, s, a] + discount[g, s, a] * v[next_state[s, a]]
                    d = abs(x - q[g, s, a])
                    if d > delta:
                        delta = d
                    q_new[g, s, a] = x
        q, q_new = q_new, q
        if delta <= tol:
            return q, sweep + 1
    return q, -1
