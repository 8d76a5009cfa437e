"""A world of your own for the root pipeline: a corridor with a lamp (docs/worlds.md).

Cells 0 .. 5 in a row; actions 0 left, 1 right, 2 toggle the lamp. The state is (cell, lamp); the goal a state
achieves is its cell, so each goal is a set of two states (lamp on, lamp off). Entering the last cell with the lamp
on ends the episode (an externally terminal state). Importing this module registers ``LampCorridor-v0``.
"""

import gymnasium as gym
import numpy as np


class LampCorridorEnv(gym.Env):
    """Deterministic and discrete: what the ``gym`` world kind needs (uvfa.envs.gym_world)."""

    def __init__(self, length: int = 6):
        self.length = length
        self.action_space = gym.spaces.Discrete(3)
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(length + 1,), dtype=np.float32)

    def _obs(self):
        obs = np.zeros(self.length + 1, dtype=np.float32)
        obs[self.cell] = 1.0
        obs[-1] = float(self.lamp)
        return obs

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.cell, self.lamp = 0, False
        return self._obs(), {}

    def step(self, action):
        if action == 0:
            self.cell = max(self.cell - 1, 0)
        elif action == 1:
            self.cell = min(self.cell + 1, self.length - 1)
        else:
            self.lamp = not self.lamp
        terminated = self.cell == self.length - 1 and self.lamp
        return self._obs(), 0.0, terminated, False, {}


def cell(env) -> int:
    """The achieved goal (env.goal: lamp_corridor:cell): the agent's cell, whatever the lamp."""
    return env.cell


def state(env) -> tuple[int, bool]:
    """The state's identity (env.state_key: lamp_corridor:state)."""
    return (env.cell, env.lamp)


gym.register(id="LampCorridor-v0", entry_point=LampCorridorEnv)
