"""The tabular MDP every world compiles to: deterministic successors and an external discount (section 2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TabularMDP"]


@dataclass(frozen=True)
class TabularMDP:
    """A deterministic tabular MDP.

    next_state: (S, A) int, the successor of each state and action.
    gamma_ext: (S,) float, the external discount gamma_ext(s); 0 marks an externally terminal state.
    """

    next_state: np.ndarray
    gamma_ext: np.ndarray

    @property
    def n_states(self) -> int:
        return int(self.next_state.shape[0])

    @property
    def n_actions(self) -> int:
        return int(self.next_state.shape[1])
