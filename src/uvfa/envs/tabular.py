"""The one tabular goal-env base: a Gymnasium env over a deterministic :class:`TabularMDP` and its goals.

Section 2 of the paper: a goal g is a set of states (a state, where ``mdp.achieved`` is None); the pseudo-reward
R_g(s, a, s') = 1 iff achieved(s') = g and gamma_ext(s) != 0, and the pseudo-discount gamma_g(s') = 0 on entering g
(or an externally terminal state), which ends the episode.
The gridworld and LavaWorld envs differ only in how they observe a state and draw a start; they subclass this.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from uvfa.core.goals import pseudo_discount, pseudo_reward
from uvfa.core.mdp import TabularMDP

__all__ = ["TabularGoalEnv", "goal_step"]


def goal_step(mdp: TabularMDP, state: int, goal: int, action: int) -> tuple[int, float, bool]:
    """One step of goal ``goal``'s MDP from ``state`` (section 2): (s' = T(s, a), R_g(s, a, s'), whether the
    pseudo-discount gamma_g(s') is 0, which ends the episode: s' achieves g or is externally terminal)."""
    s_next = int(mdp.next_state[state, action])
    achieved = mdp.goal_of(np.array(s_next))
    reward = float(pseudo_reward(achieved, np.array(goal), mdp.gamma_ext[state]))
    terminated = bool(pseudo_discount(achieved, np.array(goal), mdp.gamma_ext[s_next]) == 0)
    return s_next, reward, terminated


class TabularGoalEnv(gym.Env):
    """Base class: subclasses set ``observation_space`` and define ``_obs``, ``_info`` and ``_draw_start``.

    ``reset(options={"goal": g, "state": s})`` fixes the goal (a goal index) and the start (a state index); otherwise
    the goal is drawn uniformly among all goals and the start by ``_draw_start(goal)``. ``step`` moves by ``mdp.next_state``
    and pays the pseudo-reward; it terminates when the pseudo-discount of the next state is 0. No truncation.
    """

    metadata = {"render_modes": ["ansi"]}

    def __init__(self, mdp: TabularMDP, render_mode: str | None = None):
        self.mdp = mdp
        self.n_states = mdp.n_states
        self.n_goals = mdp.n_goals
        self.action_space = gym.spaces.Discrete(mdp.n_actions)
        self.render_mode = render_mode
        self._state = 0
        self._goal = 0

    def _obs(self) -> dict:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def _info(self) -> dict:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def _draw_start(self, goal: int) -> int:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        goal = options.get("goal")
        self._goal = int(self.np_random.integers(self.n_goals)) if goal is None else self._check_state("goal", goal)
        state = options.get("state")
        self._state = self._draw_start(self._goal) if state is None else self._check_state("state", state)
        return self._obs(), self._info()

    def _check_state(self, what: str, value) -> int:
        """A state (or goal) index in [0, S) (or [0, G)); a bool is refused although Python counts it as an int."""
        bound = self.n_goals if what == "goal" else self.n_states
        if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool) and 0 <= int(value) < bound):
            raise ValueError(f"options[{what!r}] must be a {what} index in [0, {bound}), got {value!r}")
        return int(value)

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action must be in [0, {self.action_space.n}), got {action!r}")
        self._state, reward, terminated = goal_step(self.mdp, self._state, self._goal, int(action))
        return self._obs(), reward, terminated, False, self._info()
