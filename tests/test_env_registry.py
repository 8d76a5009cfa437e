"""One Minigrid-style conformance check over every registered ``uvfa/*`` environment: a new env is checked
without a list to keep. Each passes Gymnasium's env checker, carries a spec-sheet docstring, and replays the
same trajectory from the same seed."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from uvfa.envs import TabularGoalEnv, register_all_envs

ENV_IDS = register_all_envs()
STEPS = 60


def test_the_registry_holds_every_world():
    assert "uvfa/FourRooms-v0" in ENV_IDS and "uvfa/MsPacman-v0" in ENV_IDS
    assert sum(i.startswith("uvfa/LavaWorld") for i in ENV_IDS) >= 4, ENV_IDS
    assert register_all_envs() == ENV_IDS  # idempotent


def test_importing_uvfa_envs_registers_every_world_without_loading_the_ale():
    """As importing minigrid registers its worlds: gym.make works after `import uvfa.envs` (or with the
    `module:id` form, which imports it), and Ms Pacman's Arcade Learning Environment loads only in its gym.make."""
    code = (
        "import sys, gymnasium as gym\n"
        "env = gym.make('uvfa.envs:uvfa/FourRooms-v0'); env.reset(seed=0); env.close()\n"
        "ids = sorted(i for i in gym.registry if i.startswith('uvfa/'))\n"
        "assert 'ale_py' not in sys.modules, 'importing uvfa.envs loaded the ALE'\n"
        "import uvfa.envs\n"
        "assert tuple(ids) == uvfa.envs.register_all_envs(), ids\n"
        "gym.make('uvfa/MsPacman-v0').close()\n"
        "assert 'ale_py' in sys.modules\n"
        "print(len(ids))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert int(proc.stdout) == len(ENV_IDS)


def rollout(env_id: str, seed: int) -> list:
    env = gym.make(env_id)
    try:
        env.action_space.seed(seed)
        flat = lambda obs: np.asarray(gym.spaces.flatten(env.observation_space, obs)).copy()  # noqa: E731
        obs, info = env.reset(seed=seed)
        steps = [(flat(obs), None, None)]
        for _ in range(STEPS):
            action = env.action_space.sample()
            obs, reward, terminated, truncated, info = env.step(action)
            steps.append((flat(obs), float(reward), (bool(terminated), bool(truncated))))
            if terminated or truncated:
                obs, info = env.reset()
        return steps
    finally:
        env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_checker_passes(env_id):
    env = gym.make(env_id)
    try:
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_has_a_spec_sheet(env_id):
    doc = type(gym.make(env_id).unwrapped).__doc__ or ""
    for heading in ("Observation", "Action", "Reward"):
        assert heading.lower() in doc.lower(), f"{env_id}: its class docstring has no {heading} section"


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_trajectory(env_id):
    a, b = rollout(env_id, 3), rollout(env_id, 3)
    assert len(a) == len(b)
    for (oa, ra, da), (ob, rb, db) in zip(a, b):
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb and da == db


@pytest.mark.parametrize("env_id", [i for i in ENV_IDS if isinstance(gym.make(i).unwrapped, TabularGoalEnv)])
@pytest.mark.parametrize("bad", [True, -1, 1.0, "0", 10**6])
def test_tabular_envs_refuse_what_is_not_a_state_index(env_id, bad):
    """One base, one rule: the gridworld used to take True as state 1, LavaWorld refused it."""
    env = gym.make(env_id)
    with pytest.raises(ValueError, match="must be a state index"):
        env.reset(options={"state": bad})
    with pytest.raises(ValueError, match="must be a goal index"):
        env.reset(options={"goal": bad})
