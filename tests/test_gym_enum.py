"""Exact enumeration of Gymnasium worlds (uvfa.envs.gym_enum): hand-counted Minigrid worlds, an independent
BFS that replays action paths from a fresh reset, and the one-line ConfigErrors for bad inputs."""

from __future__ import annotations

import copy
import itertools

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from uvfa.core.errors import ConfigError, UvfaError
from uvfa.envs.gym_enum import (
    GOAL_BUILTINS,
    KEY_BUILTINS,
    MINIGRID_GOALS,
    Enumeration,
    agent_cell,
    enumerate_world,
    grid_walls,
    make_env,
    minigrid_key,
    resolve_function,
)

# Minigrid: actions 0 left, 1 right, 2 forward, 3 pickup, 4 drop, 5 toggle, 6 done;
# agent_dir 0 east, 1 south, 2 west, 3 north; agent_pos is (x, y) = (col, row).
EAST, SOUTH, WEST, NORTH = 0, 1, 2, 3


def enum(env_id: str, actions=(0, 1, 2), max_states: int = 100_000, key_fn=minigrid_key, **kwargs) -> Enumeration:
    env, obs = make_env(env_id, {}, 0)
    return enumerate_world(env, obs, actions, max_states, agent_cell, key_fn, **kwargs)


def state_of(en: Enumeration, row: int, col: int, direction: int) -> int:
    """The index of the state with the agent at (row, col) heading `direction` (Empty worlds: one per cell and heading)."""
    hits = np.flatnonzero((en.cells[:, 0] == row) & (en.cells[:, 1] == col) & (en.dirs == direction))
    assert len(hits) == 1
    return int(hits[0])


def one_line_config_error(excinfo, param: str) -> str:
    msg = str(excinfo.value)
    assert isinstance(excinfo.value, UvfaError)
    assert msg.startswith(param + ": "), msg
    assert "\n" not in msg
    return msg


# ------------------------------------------------------------------------------------ hand counts


def test_empty_5x5_left_right_forward_hand_count():
    # Empty-5x5: a 3x3 interior, (row, col) 1..3; the agent starts at (1, 1) heading east; the goal square is
    # (3, 3) and entering it terminates. The 8 other cells are reachable with all 4 headings: 8 * 4 = 32.
    # The goal cell is entered only by moving forward into it, from (3, 2) heading east or from (2, 3) heading
    # south, and a terminal state is not expanded (no turning on it): 2 more. 32 + 2 = 34.
    en = enum("MiniGrid-Empty-5x5-v0")
    assert en.n_states == 34
    assert en.actions == (0, 1, 2)
    assert en.next_state.shape == (34, 3) and en.next_state.dtype == np.int64
    assert (en.cells[0] == (1, 1)).all() and en.dirs[0] == EAST
    # the reset state: left heads north (state 1, found first), right heads south (2), forward moves to (1, 2) (3)
    assert en.next_state[0].tolist() == [1, 2, 3]
    assert state_of(en, 1, 1, NORTH) == 1 and state_of(en, 1, 1, SOUTH) == 2 and state_of(en, 1, 2, EAST) == 3
    # north at (1, 1): left heads west (new: 4), right heads east (0), forward bumps the wall (stays: 1)
    assert en.next_state[1].tolist() == [4, 0, 1]
    # terminal: the two goal states, both at (3, 3), absorbing
    goal_states = np.flatnonzero(en.terminal)
    assert sorted(en.dirs[goal_states].tolist()) == [EAST, SOUTH]
    assert (en.cells[goal_states] == (3, 3)).all()
    for s in goal_states:
        assert (en.next_state[s] == s).all()
    assert en.next_state[state_of(en, 3, 2, EAST), 2] in goal_states
    assert en.next_state[state_of(en, 2, 3, SOUTH), 2] in goal_states
    # BFS order: keys distinct, and every state but the reset one is a successor of an earlier state
    assert len(set(en.keys)) == 34
    for s in range(1, 34):
        assert (en.next_state[:s] == s).any()
    assert en.copies is None


def test_empty_5x5_left_forward_hand_count():
    # Left only still turns all the way round (three lefts make a right), so the same 34 states are reachable:
    # 8 cells * 4 headings, and the goal cell entered heading east or south.
    en = enum("MiniGrid-Empty-5x5-v0", actions=[0, 2])
    assert en.n_states == 34 and int(en.terminal.sum()) == 2
    # reset: left heads north (1), forward moves to (1, 2) heading east (2)
    assert en.next_state[0].tolist() == [1, 2]
    assert state_of(en, 1, 1, NORTH) == 1 and state_of(en, 1, 2, EAST) == 2


def test_empty_5x5_forward_only_and_turns_only_hand_count():
    # forward only: (1, 1) -> (1, 2) -> (1, 3), then the wall: 3 states, the last one a self-loop
    en = enum("MiniGrid-Empty-5x5-v0", actions=[2])
    assert en.n_states == 3
    assert en.next_state[:, 0].tolist() == [1, 2, 2]
    assert en.cells.tolist() == [[1, 1], [1, 2], [1, 3]]
    assert not en.terminal.any()
    # turns only: the 4 headings at (1, 1)
    en = enum("MiniGrid-Empty-5x5-v0", actions=[0, 1])
    assert en.n_states == 4
    assert sorted(en.dirs.tolist()) == [0, 1, 2, 3]


def test_four_rooms_1040_states():
    en = enum("MiniGrid-FourRooms-v0")
    assert en.n_states == 1040
    # 260 free cells, each with its 4 headings; the goal cell's states are the terminal ones
    assert en.n_goals == len({tuple(c) for c in en.cells.tolist()}) == 260
    terminal_cells = {tuple(c) for c in en.cells[en.terminal].tolist()}
    assert len(terminal_cells) == 1
    walls = grid_walls(make_env("MiniGrid-FourRooms-v0", {}, 0)[0])
    assert walls.shape == (19, 19)
    assert not walls[en.cells[:, 0], en.cells[:, 1]].any()


# --------------------------------------------------------------------------------- independent BFS


def plain_key(u) -> tuple:
    """A state key written here: grid encoding bytes, agent cell, heading and what the agent carries."""
    carrying = None if u.carrying is None else (u.carrying.type, u.carrying.color)
    return u.grid.encode().tobytes(), int(u.agent_pos[0]), int(u.agent_pos[1]), int(u.agent_dir), carrying


def replay_bfs(env_id: str, actions) -> tuple[set, set, set]:
    """A plain BFS with no copying: every successor is found by replaying its action path from reset(seed=0).
    Returns (keys, transitions as (key, action, key), terminal keys)."""
    env = gym.make(env_id)

    def run(path: tuple) -> tuple:
        env.reset(seed=0)
        terminated = False
        for a in path:
            _, _, terminated, _, _ = env.step(a)
        return plain_key(env.unwrapped), bool(terminated)

    start, _ = run(())
    paths, terminal, order, edges = {start: ()}, {start: False}, [start], set()
    for key in order:  # order grows as states are found
        for a in actions:
            if terminal[key]:
                edges.add((key, a, key))
                continue
            nxt, term = run(paths[key] + (a,))
            if nxt not in paths:
                paths[nxt], terminal[nxt] = paths[key] + (a,), term
                order.append(nxt)
            assert terminal[nxt] == term
            edges.add((key, a, nxt))
    env.close()
    return set(paths), edges, {k for k, t in terminal.items() if t}


@pytest.mark.parametrize(
    "env_id, actions, n_states",
    [("MiniGrid-Empty-5x5-v0", (0, 1, 2), 34), ("MiniGrid-DoorKey-5x5-v0", (0, 1, 2, 3, 4, 5), 270)],
)
def test_matches_replay_bfs(env_id, actions, n_states):
    keys, edges, terminal = replay_bfs(env_id, actions)
    en = enum(env_id, actions=actions, key_fn=plain_key)
    assert en.n_states == len(keys) == n_states
    assert set(en.keys) == keys
    got = {(en.keys[s], a, en.keys[en.next_state[s, i]]) for s in range(en.n_states) for i, a in enumerate(en.actions)}
    assert got == edges
    assert {en.keys[s] for s in np.flatnonzero(en.terminal)} == terminal
    # Minigrid's own key tells the same states apart (in DoorKey the carried key is the one missing from the grid)
    assert enum(env_id, actions=actions).n_states == n_states


def test_keep_copies_step_the_real_env_from_any_state():
    en = enum("MiniGrid-DoorKey-5x5-v0", actions=None, keep_copies=True)
    assert en.actions == tuple(range(7)) and len(en.copies) == en.n_states
    for s in range(0, en.n_states, 17):
        assert minigrid_key(en.copies[s]) == en.keys[s]
        if en.terminal[s]:
            continue
        for i, a in enumerate(en.actions):
            c = copy.deepcopy(en.copies[s])
            c.step(a)
            assert minigrid_key(c) == en.keys[en.next_state[s, i]]
    # the copies are not the env: stepping one leaves the others alone
    assert en.copies[0] is not en.copies[1]


def test_minigrid_key_is_minigrid_hash_with_plain_ints():
    env, _ = make_env("MiniGrid-Empty-5x5-v0", {}, 0)
    u = env.unwrapped
    assert minigrid_key(env) == u.hash()  # at reset agent_pos holds plain ints
    moved = copy.deepcopy(env)
    moved.unwrapped.agent_pos = tuple(np.int64(v) for v in u.agent_pos)  # what a forward step leaves there
    assert minigrid_key(moved) == minigrid_key(env)
    assert KEY_BUILTINS["minigrid"] is minigrid_key


# ----------------------------------------------------------------------------- goals, observations


def test_agent_cell_goals():
    en = enum("MiniGrid-Empty-5x5-v0")
    cells = [tuple(c) for c in en.cells.tolist()]
    assert en.n_goals == len(set(cells)) == 9
    assert en.achieved.dtype == np.int64
    for s, cell in enumerate(cells):
        assert en.goal_values[en.achieved[s]] == cell
    assert en.goal_values[0] == (1, 1)  # first appearance in BFS order
    assert MINIGRID_GOALS == ("agent_cell",) and GOAL_BUILTINS["agent_cell"] is agent_cell
    assert agent_cell(make_env("MiniGrid-Empty-5x5-v0", {}, 0)[0]) == (1, 1)


def test_minigrid_observations():
    env, obs = make_env("MiniGrid-Empty-5x5-v0", {}, 0)
    # Dict leaves in sorted key order: direction (Discrete(4) -> 4, one-hot), image (7x7x3 -> 147); mission left out
    assert spaces.flatten(env.observation_space["direction"], 2).tolist() == [0, 0, 1, 0]
    en = enumerate_world(env, obs, [0, 1, 2], 100, agent_cell, minigrid_key)
    assert en.observations.shape == (34, 4 + 7 * 7 * 3) and en.observations.dtype == np.float32
    assert (en.observations[:, :4].argmax(axis=1) == en.dirs).all()
    assert (en.observations[:, :4].sum(axis=1) == 1).all()
    assert (en.observations[0, 4:] == obs["image"].ravel()).all()
    assert len({row.tobytes() for row in en.observations}) > 1


def test_grid_walls():
    env, _ = make_env("MiniGrid-Empty-5x5-v0", {}, 0)
    walls = grid_walls(env)
    assert walls.dtype == bool and walls.shape == (5, 5)
    expected = np.ones((5, 5), dtype=bool)
    expected[1:4, 1:4] = False
    assert (walls == expected).all()
    assert grid_walls(LineEnv()) is None


# ------------------------------------------------------------------------------------ custom envs


class LineEnv(gym.Env):
    """Cells 0..4 on a line, action 0 left, 1 right; entering cell 4 terminates."""

    action_space = spaces.Discrete(2)
    observation_space = spaces.Discrete(5)

    def __init__(self):
        self.pos = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = 0
        return self.pos, {}

    def step(self, action):
        self.pos = max(0, self.pos - 1) if action == 0 else min(4, self.pos + 1)
        return self.pos, 0.0, self.pos == 4, False, {}


def pos_of(u):
    return u.pos


def test_custom_line_env():
    env = LineEnv()
    obs, _ = env.reset(seed=0)
    en = enumerate_world(env, obs, None, 10, pos_of, pos_of, keep_copies=True)
    assert en.keys == (0, 1, 2, 3, 4)
    assert en.next_state.tolist() == [[0, 1], [0, 2], [1, 3], [2, 4], [4, 4]]
    assert en.terminal.tolist() == [False, False, False, False, True]
    assert en.goal_values == (0, 1, 2, 3, 4) and en.achieved.tolist() == [0, 1, 2, 3, 4]
    assert (en.observations == np.eye(5, dtype=np.float32)).all()  # Discrete observations: one-hot
    assert en.cells is None and en.dirs is None
    assert [c.pos for c in en.copies] == [0, 1, 2, 3, 4]
    assert env.pos == 0  # the env given is never stepped


_DRAWS = itertools.count(1)


class CoinEnv(LineEnv):
    """Action 1 moves to a fresh number from a module-level counter, which a deep copy does not restore."""

    observation_space = spaces.Box(0.0, 1e9, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        if action == 1:
            self.pos = next(_DRAWS)
        return np.full(1, self.pos, np.float32), 0.0, False, False, {}


class SometimesTerminalEnv(LineEnv):
    """Action 0 enters cell 1 terminating, action 1 enters it without: deterministic steps, two flags."""

    def step(self, action):
        self.pos = 1
        return 1, 0.0, action == 0, False, {}


def test_not_deterministic():
    env = CoinEnv()
    obs, _ = env.reset(seed=0)
    with pytest.raises(ConfigError) as excinfo:
        enumerate_world(env, obs, [0, 1], 10, pos_of, pos_of)
    msg = one_line_config_error(excinfo, "env.id")
    assert "'CoinEnv' is not deterministic: state 0 (key 0) action 1 gave keys" in msg
    env = SometimesTerminalEnv()
    obs, _ = env.reset(seed=0)
    with pytest.raises(ConfigError) as excinfo:
        enumerate_world(env, obs, [0, 1], 10, pos_of, pos_of)
    msg = one_line_config_error(excinfo, "env.id")
    assert "not deterministic: state 0 (key 0) action 1 entered state 1" in msg and "terminated=True" in msg


# ------------------------------------------------------------------------------------- bad inputs


def test_unknown_id_suggests_close_matches():
    with pytest.raises(ConfigError) as excinfo:
        make_env("MiniGrid-FourRoom-v0", {}, 0)
    msg = one_line_config_error(excinfo, "env.id")
    assert "unknown Gymnasium id 'MiniGrid-FourRoom-v0' (did you mean 'MiniGrid-FourRooms-v0'" in msg
    assert "imported" in msg
    with pytest.raises(ConfigError) as excinfo:
        make_env("no_such_module_xyz:Foo-v0", {}, 0)
    assert "cannot import 'no_such_module_xyz'" in one_line_config_error(excinfo, "env.id")
    env, obs = make_env("minigrid:MiniGrid-Empty-5x5-v0", {}, 0)
    assert env.spec.id == "MiniGrid-Empty-5x5-v0" and obs["image"].shape == (7, 7, 3)


def test_continuous_action_space():
    with pytest.raises(ConfigError) as excinfo:
        make_env("Pendulum-v1", {}, 0)
    assert "'Pendulum-v1' has a continuous action space" in one_line_config_error(excinfo, "env.id")


def test_bad_kwargs_and_seed():
    with pytest.raises(ConfigError) as excinfo:
        make_env("MiniGrid-Empty-5x5-v0", {"bogus": 1}, 0)
    assert "bogus" in one_line_config_error(excinfo, "env.kwargs")
    with pytest.raises(ConfigError) as excinfo:
        make_env("MiniGrid-Empty-5x5-v0", ["size", 5], 0)
    one_line_config_error(excinfo, "env.kwargs")
    with pytest.raises(ConfigError) as excinfo:
        make_env("MiniGrid-Empty-5x5-v0", {}, "0")
    one_line_config_error(excinfo, "env.seed")
    env, _ = make_env("MiniGrid-Empty-5x5-v0", {"size": 6}, 0)
    assert env.unwrapped.width == 6


def test_max_states():
    assert enum("MiniGrid-Empty-5x5-v0", max_states=34).n_states == 34
    with pytest.raises(ConfigError) as excinfo:
        enum("MiniGrid-Empty-5x5-v0", max_states=33)
    msg = one_line_config_error(excinfo, "env.max_states")
    assert "more than 33 states reachable from the reset state of 'MiniGrid-Empty-5x5-v0'" in msg
    for bad in (0, -1, 2.5, True, "10"):
        with pytest.raises(ConfigError) as excinfo:
            enum("MiniGrid-Empty-5x5-v0", max_states=bad)
        one_line_config_error(excinfo, "env.max_states")


@pytest.mark.parametrize("actions", [[0, 7], [0, 0], [-1], [], "012", [1.0], [True], 3])
def test_bad_actions(actions):
    with pytest.raises(ConfigError) as excinfo:
        enum("MiniGrid-Empty-5x5-v0", actions=actions)
    one_line_config_error(excinfo, "env.actions")


def test_numpy_actions_are_fine():
    assert enum("MiniGrid-Empty-5x5-v0", actions=np.array([0, 2])).actions == (0, 2)


def test_resolve_function():
    assert resolve_function("agent_cell", "env.goal", GOAL_BUILTINS) is agent_cell
    assert resolve_function("uvfa.envs.gym_enum:minigrid_key", "env.state_key", KEY_BUILTINS) is minigrid_key
    assert resolve_function("os.path:join", "env.goal", {}) is __import__("os").path.join
    cases = [
        ("nope:nothing", "env.goal", "cannot import 'nope:nothing'"),
        ("uvfa.envs.gym_enum:nothing", "env.state_key", "has no attribute 'nothing'"),
        ("os:sep", "env.goal", "is not callable"),
        ("agent_cel", "env.goal", "neither a built-in (agent_cell) nor 'module:function'"),
        (":x", "env.goal", "nor 'module:function'"),
        (None, "env.state_key", "'module:function'"),
    ]
    for spec, param, text in cases:
        with pytest.raises(ConfigError) as excinfo:
            resolve_function(spec, param, GOAL_BUILTINS if param == "env.goal" else KEY_BUILTINS)
        assert text in one_line_config_error(excinfo, param)


def boom(u):
    raise RuntimeError("no goal\nhere")


def as_list(u):
    return [1, 2]


@pytest.mark.parametrize("which, param", [("goal", "env.goal"), ("key", "env.state_key")])
def test_goal_and_key_functions_that_fail(which, param):
    env, obs = make_env("MiniGrid-Empty-5x5-v0", {}, 0)
    for fn, text in [
        (boom, "tests:boom raised RuntimeError: no goal here"),
        (as_list, "tests:boom returned an unhashable list"),
    ]:
        fns = {"goal_fn": agent_cell, "key_fn": minigrid_key, ("goal_fn" if which == "goal" else "key_fn"): fn}
        with pytest.raises(ConfigError) as excinfo:
            enumerate_world(env, obs, [0, 1, 2], 100, goal_name="tests:boom", key_name="tests:boom", **fns)
        assert text in one_line_config_error(excinfo, param)
