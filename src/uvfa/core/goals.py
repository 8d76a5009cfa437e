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
