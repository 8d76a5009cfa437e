"""Ms Pacman env (section 5.2, supplement C): pellets from RAM, teleport restarts, goals."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from uvfa.envs import ms_pacman as mp

PACMAN_RGB = (210, 164, 74)


@pytest.fixture(scope="module")
def env():
    e = mp.MsPacmanEnv(episode_length=200, render_mode="rgb_array")
    yield e
    e.close()


def test_layout_matches_the_frame_260_screen(env):
    env.ale.restoreState(env._start)
    env.ale.act(0)
    screen = env.render()
    wall = (screen == np.array(mp.WALL_RGB, np.uint8)).all(-1)
    found = np.zeros((mp.PELLET_ROWS, mp.PELLET_COLS), bool)
    for i, y in enumerate(mp.PELLET_ROW_Y):
        for j, x in enumerate(mp.PELLET_COLUMN_X):
            found[i, j] = (
                wall[y : y + 2, x : x + 4].all()
                and not wall[y - 1, x : x + 4].any()
                and not wall[y + 2, x : x + 4].any()
            )
    assert found.sum() == 150
    assert [("".join("P" if v else "." for v in row)) for row in found] == list(mp.MAZE1_PELLET_LAYOUT)


def test_start_state_has_all_150_pellets(env):
    env.ale.restoreState(env._start)
    assert env.ale.getEpisodeFrameNumber() == mp.START_FRAME
    bits = mp.decode_pellets(env.ale.getRAM())
    assert bits.shape == (150,) and bits.dtype == bool and bits.all()
    _, info = env.reset(seed=0, options={"cell": (88, 98)})  # the game's own start position
    assert info["pellets"].all() and info["lives"] == 3


def test_decode_pellets_bit_layout():
    ram = np.zeros((3, 128), np.uint8)
    ram[0, 59 + 3 * 2 + 1] = 1 << 1  # row 2, byte b bit 1 -> column 4
    ram[1, 59 + 3 * 13 + 0] = 1 << 4  # row 13, byte a bit 4 -> column 17
    ram[2, 59 + 3 * 1 + 0] = 1 << 6  # row 1, byte a bit 6 -> column 0: a power pill, dropped
    bits = mp.decode_pellets(ram)
    assert bits.shape == (3, 150)
    assert mp.PELLETS[bits[0]].tolist() == [[40, 31]]
    assert mp.PELLETS[bits[1]].tolist() == [[148, 163]]
    assert not bits[2].any()
    with pytest.raises(ValueError):
        mp.decode_pellets(np.zeros(64, np.uint8))


def test_pellet_table_order_and_features():
    assert mp.PELLETS.shape == (150, 2)
    order = np.lexsort((mp.PELLETS[:, 0], mp.PELLETS[:, 1]))  # row-major: y, then x
    assert (order == np.arange(150)).all()
    f = mp.pellet_features()
    assert f.shape == (150, 2) and f.min() == 0.0 and f.max() == 1.0
    assert np.allclose(f[0], [0, 0]) and np.allclose(f[-1], [1, 1])
    assert np.allclose(f[:, 0], (mp.PELLETS[:, 0] - 8) / 140) and np.allclose(f[:, 1], (mp.PELLETS[:, 1] - 7) / 156)


def test_eating_a_pellet_clears_exactly_its_bit_on_the_reward_step(env):
    _, info = env.reset(options={"cell": (18, 2)})  # top-left corridor; pellets to the right
    eaten = []
    for _ in range(10):
        before = info["pellets"]
        _, reward, terminated, _, info = env.step(1)  # right
        cleared = np.flatnonzero(before & ~info["pellets"])
        assert not (~before & info["pellets"]).any()
        if reward == 10:
            assert len(cleared) == 1
            (g,) = cleared
            px, py = mp.PELLETS[g]
            assert py == 7 and info["x"] - 12 <= px + 3 and px <= info["x"] - 4  # under the sprite
            eaten.append(g)
        else:
            assert len(cleared) == 0
        assert not terminated
    assert len(eaten) >= 2


def test_teleport_lands_where_asked(env):
    cells = mp.legal_cells()
    for x, y in cells[::37]:
        obs, info = env.reset(options={"cell": (int(x), int(y))})
        assert (info["x"], info["y"]) == (x, y)
        assert (mp.legal_cells()[info["cell"]] == (x, y)).all()
        sprite = (env.render() == np.array(PACMAN_RGB, np.uint8)).all(-1)
        ys, xs = np.nonzero(sprite)
        assert len(xs) and x - 12 <= xs.min() and xs.max() <= x - 4 and y + 1 <= ys.min() and ys.max() <= y + 10
        assert (obs == obs[-1]).all()  # a restart fills the stack with its frame


def test_legal_cells_and_cell_index():
    cells = mp.legal_cells()
    assert cells.shape == (262, 2) and cells.dtype == np.int64
    assert np.isin(cells[:, 0], mp.GRID_X).all() and np.isin(cells[:, 1], mp.GRID_Y).all()
    assert (np.lexsort((cells[:, 0], cells[:, 1])) == np.arange(len(cells))).all()
    assert (mp.cell_of(cells[:, 0], cells[:, 1]) == np.arange(len(cells))).all()
    assert mp.cell_of(cells[5, 0] + 1, cells[5, 1]) == 5


def test_every_legal_cell_lets_pacman_move(env):
    stuck = []
    for x, y in mp.legal_cells():
        for action in range(4):
            env.reset(options={"cell": (int(x), int(y))})
            _, _, _, _, info = env.step(action)
            _, _, _, _, info = env.step(action)
            if (info["x"], info["y"]) != (x, y):
                break
        else:
            stuck.append((int(x), int(y)))
    assert stuck == []


def test_a_wall_cell_does_not_move(env):
    # control for the check above: inside the wall block at the top-left (screen x 16..27, y 15..25)
    for action in range(4):
        env.reset(options={"cell": (34, 14)})
        for _ in range(2):
            _, _, _, _, info = env.step(action)
        assert (info["x"], info["y"]) == (34, 14)


def test_random_restarts_land_on_legal_cells(env):
    legal = {tuple(c) for c in mp.legal_cells().tolist()}
    seen = set()
    env.reset(seed=123)
    for _ in range(300):
        _, info = env.reset()
        assert (info["x"], info["y"]) in legal
        seen.add((info["x"], info["y"]))
    assert len(seen) > 150  # uniform over 262 cells


def test_equal_seeds_give_equal_rollouts(env):
    def rollout(e):
        obs, info = e.reset(seed=7)
        rng = np.random.default_rng(1)
        out = [(obs, info["x"], info["y"], info["pellets"])]
        for _ in range(60):
            obs, r, term, trunc, info = e.step(int(rng.integers(4)))
            out.append((obs, r, term, trunc, info["x"], info["y"], info["pellets"], info["lives"]))
            if term or trunc:
                obs, info = e.reset()
                out.append((obs, info["x"], info["y"]))
        return out

    other = gym.make(mp.ENV_ID, episode_length=200)
    a, b = rollout(env), rollout(other)
    other.close()
    assert len(a) == len(b)
    for u, v in zip(a, b):
        for p, q in zip(u, v):
            assert np.array_equal(p, q)


def test_truncation_after_episode_length():
    e = mp.MsPacmanEnv(episode_length=3)
    _, info = e.reset(seed=0, options={"cell": (18, 2)})
    flags = [e.step(1)[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]
    with pytest.raises(ValueError):
        mp.MsPacmanEnv(episode_length=0)


def test_losing_a_life_terminates(env):
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(2000):
        _, _, terminated, truncated, info = env.step(int(rng.integers(4)))
        if terminated:
            assert info["lives"] == 2
            return
        if truncated:
            env.reset()
    pytest.fail("no life lost in 2000 random steps")


def test_frozen_ghosts_take_no_life_and_stay_off_the_maze():
    """ghosts='frozen' parks the 4 ghosts at RAM (0, 0) before every frame: random play that loses lives with active
    ghosts (the test above) loses none, and after each step the ghosts are still at (0, 0) or within a frame's move."""
    env = mp.MsPacmanEnv(episode_length=10**6, ghosts="frozen")
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(1500):
        _, _, terminated, _, info = env.step(int(rng.integers(4)))
        assert not terminated and info["lives"] == 3
        ram = env.ale.getRAM()
        ghosts = ram[np.r_[mp.RAM_GHOST_X : mp.RAM_GHOST_X + 4, mp.RAM_GHOST_Y : mp.RAM_GHOST_Y + 4]].astype(int)
        assert np.minimum(ghosts, 256 - ghosts).max() <= 4  # (0, 0) give or take one frame's move (mod 256)
    with pytest.raises(ValueError, match="ghosts must be one of active, frozen"):
        mp.MsPacmanEnv(ghosts="gone")


def test_observe_at_equals_reset_observation(env):
    cell = tuple(int(v) for v in mp.legal_cells()[100])
    obs, _ = env.reset(options={"cell": cell})
    state = env.np_random.bit_generator.state
    assert np.array_equal(env.observe_at(cell), obs)
    assert env.np_random.bit_generator.state == state
    many = env.observe_cells(mp.legal_cells()[[0, 100]])
    assert many.shape == (2, 4, 84, 84) and many.dtype == np.uint8 and np.array_equal(many[1], obs)


def test_invalid_arguments(env):
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(4)
    with pytest.raises(ValueError):
        env.reset(options={"cell": (300, 2)})
    with pytest.raises(ValueError):
        env.reset(options={"cell": "a"})


def test_env_checker_passes():
    made = gym.make(mp.ENV_ID, episode_length=20, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker reports soft failures as warnings
        check_env(made.unwrapped)
    made.close()


def test_pseudo_rewards_hand_computed():
    # 3 goals, 4 transitions; goal 2 is gone from the start; goal 0 is eaten at t = 1;
    # goal 1 is eaten at t = 3, the step a life is lost.
    before = np.array([[1, 1, 0], [1, 1, 0], [0, 1, 0], [0, 1, 0]], bool)
    after = np.array([[1, 1, 0], [0, 1, 0], [0, 1, 0], [0, 0, 0]], bool)
    terminated = np.array([False, False, False, True])
    r, gamma = mp.pseudo_rewards(before, after, 0.95, terminated)
    assert np.array_equal(r, [[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0]])
    assert np.array_equal(gamma, [[0.95, 0.95, 0], [0, 0.95, 0], [0, 0.95, 0], [0, 0, 0]])
    assert r.dtype == np.float64 and gamma.dtype == np.float64
    # without terminations: a life lost on a step where nothing is eaten still cuts every goal
    r2, gamma2 = mp.pseudo_rewards(before[:1], after[:1], 0.9, np.array([True]))
    assert np.array_equal(r2, [[0, 0, 0]]) and np.array_equal(gamma2, [[0, 0, 0]])
    _, gamma3 = mp.pseudo_rewards(before, after)
    assert np.array_equal(gamma3[3], [0, 0, 0]) and np.array_equal(gamma3[0], [0.95, 0.95, 0])
    with pytest.raises(ValueError):
        mp.pseudo_rewards(before, after[:2])
