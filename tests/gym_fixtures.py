"""Gymnasium worlds and goal / key functions that the env stage must refuse (tests/test_gym_pipeline.py).

The stage imports this module by the ``env.id``, ``env.goal`` and ``env.state_key`` specs that name it
(``gym_fixtures:...``), with tests/ on its PYTHONPATH. Importing it registers ``UvfaTestCoin-v0``.
"""

from __future__ import annotations

import gymnasium as gym
from gymnasium import spaces

#: Steps taken by every CoinCorridorEnv of this process: module-level, so a deep copy of an env does not restore it.
STEPS = [0]


class CoinCorridorEnv(gym.Env):
    """Cells 0 .. 4 in a row; action 0 left, 1 right. Right from cell 2 lands on cell 3 or 4 by the parity of
    :data:`STEPS`, which two copies of the env stepped one after the other see differently: the world is not
    deterministic at state 2 (cell 2, found third by breadth-first search), action 1; the others are."""

    observation_space = spaces.Discrete(5)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = 0
        return self.pos, {}

    def step(self, action):
        STEPS[0] += 1
        if action == 0:
            self.pos = max(0, self.pos - 1)
        elif self.pos == 2:
            self.pos = 3 + STEPS[0] % 2
        else:
            self.pos = min(4, self.pos + 1)
        return self.pos, 0.0, False, False, {}


def position(env) -> int:
    """The corridor's goal and state key: the agent's cell."""
    return env.pos


def raises(env):
    """A goal or key function that fails on every state."""
    raise RuntimeError("no value\nfor this state")


def as_list(env) -> list:
    """A goal or key function whose value cannot be a dict key (a Minigrid agent's cell, as a list)."""
    return [int(v) for v in env.agent_pos]


if "UvfaTestCoin-v0" not in gym.registry:
    gym.register(id="UvfaTestCoin-v0", entry_point=CoinCorridorEnv)
