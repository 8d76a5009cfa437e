"""The tabular MDP every world compiles to: deterministic successors, an external discount (section 2), and each
state's achieved goal (goals as sets of states)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TabularMDP"]


@dataclass(frozen=True)
class TabularMDP:
    """A deterministic tabular MDP.

    next_state: (S, A) int, the successor of each state and action.
    gamma_ext: (S,) float, the external discount gamma_ext(s); 0 marks an externally terminal state.
    achieved: (S,) int or None, the goal each state achieves, a goal index in [0, G): goal g is the set of states
      with achieved(s) = g (Ms Pacman's pellet, section 5.2; a Minigrid cell whatever the heading). None: every
      state is its own goal (achieved(s) = s, G = S), the paper's gridworlds and LavaWorld (section 4).
    """

    next_state: np.ndarray
    gamma_ext: np.ndarray
    achieved: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.achieved is not None:
            achieved = np.asarray(self.achieved)
            if achieved.shape != (self.n_states,) or not np.issubdtype(achieved.dtype, np.integer):
                raise ValueError(
                    f"achieved must be (S,) = ({self.n_states},) integers, got {achieved.dtype} {achieved.shape}"
                )
            if achieved.size and (achieved.min() < 0 or len(np.unique(achieved)) != achieved.max() + 1):
                raise ValueError("achieved must number the goals 0 .. G-1, each achieved by at least one state")

    @property
    def n_states(self) -> int:
        return int(self.next_state.shape[0])

    @property
    def n_actions(self) -> int:
        return int(self.next_state.shape[1])

    @property
    def n_goals(self) -> int:
        """G: the number of goals (S where every state is its own goal)."""
        return self.n_states if self.achieved is None else int(np.max(self.achieved, initial=-1)) + 1

    def goal_of(self, states: np.ndarray) -> np.ndarray:
        """achieved(s) of ``states`` (any shape of state indices): the states themselves where goals are states."""
        return np.asarray(states) if self.achieved is None else np.asarray(self.achieved)[states]
