"""Goals as states: pseudo-reward and pseudo-discount (section 4 of the paper).

    R_g(s, a, s') = 1 if s' = g and gamma_ext(s) != 0, else 0
    gamma_g(s)    = 0 if s = g, else gamma_ext(s)

All functions broadcast over their array arguments.
"""

from __future__ import annotations

import numpy as np


def pseudo_reward(next_state: np.ndarray, goal: np.ndarray, gamma_ext_state) -> np.ndarray:
    """R_g(s, a, s') of section 4.

    next_state: s', int array; goal: g, int array broadcastable with it;
    gamma_ext_state: gamma_ext(s) of the state the transition leaves, broadcastable.
    Returns float64 of the broadcast shape: 1.0 where s' == g and gamma_ext(s) != 0.
    """
    hit = (np.asarray(next_state) == np.asarray(goal)) & (np.asarray(gamma_ext_state) != 0)
    return hit.astype(np.float64)


def pseudo_discount(state: np.ndarray, goal: np.ndarray, gamma_ext_state) -> np.ndarray:
    """gamma_g(s) of section 4: 0 at s == g, else gamma_ext(s). float64 of the broadcast shape."""
    at_goal = np.asarray(state) == np.asarray(goal)
    return np.where(at_goal, 0.0, np.asarray(gamma_ext_state, dtype=np.float64))
