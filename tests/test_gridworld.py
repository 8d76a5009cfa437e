"""Layouts, the tabular grid model and the gymnasium environment."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.utils.env_checker import check_env

from uvfa.core.errors import ConfigError, InputError
from uvfa.envs import gridworld
from uvfa.envs.gridworld import (
    ACTION_DELTAS,
    ENV_IDS,
    FOUR_ROOMS,
    GridWorldEnv,
    grid_mdp,
    load_layout,
    parse_layout,
    register_envs,
)

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3


# --------------------------------------------------------------------------- layouts


def test_four_rooms_shape_and_free_cells(four_rooms):
    assert (four_rooms.height, four_rooms.width) == (11, 11)
    assert four_rooms.n_states == 68
    assert int((~four_rooms.walls).sum()) == 68
    # outer wall is complete
    assert four_rooms.walls[0].all() and four_rooms.walls[-1].all()
    assert four_rooms.walls[:, 0].all() and four_rooms.walls[:, -1].all()
    # the four one-cell doorways of the drawing
    for r, c in [(2, 5), (8, 5), (5, 2), (5, 8)]:
        assert not four_rooms.walls[r, c]
    assert four_rooms.to_text() == FOUR_ROOMS


def test_four_rooms_states_row_major(four_rooms):
    cells = four_rooms.cells
    assert tuple(cells[0]) == (1, 1)
    assert tuple(cells[1]) == (1, 2)
    assert tuple(cells[3]) == (1, 4)
    assert tuple(cells[4]) == (1, 6)  # (1, 5) is the wall between the top rooms
    assert tuple(cells[-1]) == (9, 9)
    # strictly increasing in row-major order
    keys = cells[:, 0] * four_rooms.width + cells[:, 1]
    assert np.all(np.diff(keys) > 0)
    index = four_rooms.state_index()
    assert index[1, 1] == 0 and index[0, 0] == -1 and index[1, 5] == -1
    np.testing.assert_array_equal(index[cells[:, 0], cells[:, 1]], np.arange(68))
    assert (index == -1).sum() == 121 - 68


def test_action_deltas():
    np.testing.assert_array_equal(ACTION_DELTAS, [[-1, 0], [0, 1], [1, 0], [0, -1]])
    assert gridworld.ACTION_NAMES == ("up", "right", "down", "left")


def _state(layout, r, c):
    return int(layout.state_index()[r, c])


def test_grid_mdp_moves_by_hand(four_rooms):
    mdp = grid_mdp(four_rooms, 0.9)
    idx = four_rooms.state_index()
    s = _state(four_rooms, 1, 1)  # top-left corner of the top-left room
    assert mdp.next_state[s, UP] == s
    assert mdp.next_state[s, LEFT] == s
    assert mdp.next_state[s, RIGHT] == idx[1, 2]
    assert mdp.next_state[s, DOWN] == idx[2, 1]
    s = _state(four_rooms, 1, 4)  # wall to the right at (1, 5)
    assert mdp.next_state[s, RIGHT] == s
    assert mdp.next_state[s, LEFT] == idx[1, 3]
    s = _state(four_rooms, 2, 5)  # the top doorway: walls above and below
    assert mdp.next_state[s, UP] == s
    assert mdp.next_state[s, DOWN] == s
    assert mdp.next_state[s, LEFT] == idx[2, 4]
    assert mdp.next_state[s, RIGHT] == idx[2, 6]
    s = _state(four_rooms, 5, 2)  # the left doorway: walls left and right
    assert mdp.next_state[s, LEFT] == s and mdp.next_state[s, RIGHT] == s
    assert mdp.next_state[s, UP] == idx[4, 2] and mdp.next_state[s, DOWN] == idx[6, 2]
    s = _state(four_rooms, 9, 9)
    assert mdp.next_state[s, DOWN] == s and mdp.next_state[s, RIGHT] == s
    np.testing.assert_array_equal(mdp.gamma_ext, np.full(68, 0.9))
    assert mdp.n_states == 68 and mdp.n_actions == 4


def test_grid_mdp_matches_loop(four_rooms):
    mdp = grid_mdp(four_rooms, 0.8)
    idx = four_rooms.state_index()
    for s, (r, c) in enumerate(four_rooms.cells):
        for a, (dr, dc) in enumerate(ACTION_DELTAS):
            rr, cc = r + dr, c + dc
            inside = 0 <= rr < four_rooms.height and 0 <= cc < four_rooms.width
            expected = idx[rr, cc] if inside and not four_rooms.walls[rr, cc] else s
            assert mdp.next_state[s, a] == expected


def test_outside_grid_is_wall():
    # no outer wall drawn: moving off the grid stays put
    # (the last row draws a wall so that this test does not depend on how all-free rows are parsed)
    layout = parse_layout("   \n  w")
    mdp = grid_mdp(layout, 0.9)
    assert layout.n_states == 5
    #                   up right down left
    expected = [
        [0, 1, 3, 0],  # (0, 0)
        [1, 2, 4, 0],  # (0, 1)
        [2, 2, 2, 1],  # (0, 2): right is off the grid, down is the wall (1, 2)
        [0, 4, 3, 3],  # (1, 0)
        [1, 4, 4, 3],  # (1, 1)
    ]
    np.testing.assert_array_equal(mdp.next_state, expected)


#: 11 columns; line 3 is two short (9 columns).
RAGGED = "wwwwwwwwwww\nw    w    w\nw        w\nw    w    w\nwwwwwwwwwww\n"


def test_parse_layout_ragged_rows_refused_naming_the_lines():
    with pytest.raises(ConfigError) as info:
        parse_layout(RAGGED, source="layouts/x.txt")
    assert str(info.value) == (
        "layouts/x.txt: line 3, column 11: line 3 has 10 columns, line 1 has 11 (rows must all be the same length)"
    )


@pytest.mark.parametrize(
    "text, message",
    [
        # a short row is no longer padded with walls
        ("w  \nw", "line 2, column 2: line 2 has 1 column, line 1 has 3"),
        # a long row, e.g. one with extra trailing spaces: a space is a free cell, so it counts
        ("www\nw w  \nwww\n", "line 2, column 4: line 2 has 5 columns, line 1 has 3"),
        # an editor that strips trailing spaces shortens a row ending in free cells
        ("    w   \n    w\n        \n", "line 2, column 6: line 2 has 5 columns, line 1 has 8"),
        # an empty line inside the layout is a row of 0 columns (only trailing ones are dropped)
        ("w w\n\nw w\n", "line 2, column 1: line 2 has 0 columns, line 1 has 3"),
        ("\nw w\n", "line 2, column 1: line 2 has 3 columns, line 1 has 0"),
        # the first row that differs from line 1 is named
        ("w w\nw w\nw  w\nw\n", "line 3, column 4: line 3 has 4 columns, line 1 has 3"),
        # ragged is reported before "no free cell"
        ("wwww\nww\n", "line 2, column 3: line 2 has 2 columns, line 1 has 4"),
    ],
)
def test_parse_layout_ragged_rows_refused(text, message):
    with pytest.raises(ConfigError) as info:
        parse_layout(text, source="mylayout")
    assert str(info.value) == f"mylayout: {message} (rows must all be the same length)"


def test_parse_layout_unknown_character_reported_before_ragged_rows():
    with pytest.raises(ConfigError, match=r"line 2, column 2: unknown character 'x'"):
        parse_layout("w w\nwx\n")


#: Two rooms with no doorway: the right room (from line 2, column 7) is cut off.
TWO_ROOMS_NO_DOOR = "wwwwwwwwwww\nw    w    w\nw    w    w\nwwwwwwwwwww\n"


def test_parse_layout_unreachable_cell_refused_naming_line_and_column():
    with pytest.raises(ConfigError) as info:
        parse_layout(TWO_ROOMS_NO_DOOR, source="layouts/x.txt")
    assert str(info.value) == (
        "layouts/x.txt: free cell at line 2, column 7 cannot be reached from the free cell at "
        "line 2, column 2 (every free cell must reach every other)"
    )


@pytest.mark.parametrize(
    "text, unreached, start",
    [
        # a single free cell walled in, below the first free cell's region
        ("wwwww\nw   w\nwwwww\nw w w\nwwwww\n", (4, 2), (2, 2)),
        # cells touching only diagonally do not reach each other
        (" w\nw \n", (2, 2), (1, 1)),
        # the first free cell (row-major) is the isolated one: the first cell of the rest is named
        (" www\nwwww\nw   \n", (3, 2), (1, 1)),
        # no outer wall: the grid's edge is a wall, there is no way round it
        ("  w  \n  w  \n", (1, 4), (1, 1)),
    ],
)
def test_parse_layout_unreachable_cell_refused(text, unreached, start):
    with pytest.raises(ConfigError) as info:
        parse_layout(text, source="mylayout")
    assert str(info.value) == (
        f"mylayout: free cell at line {unreached[0]}, column {unreached[1]} cannot be reached from the free cell "
        f"at line {start[0]}, column {start[1]} (every free cell must reach every other)"
    )


@pytest.mark.parametrize(
    "text, n_states",
    [
        (FOUR_ROOMS, 68),
        ("wwwwwwwwwww\nw    w    w\nw         w\nwwwwwwwwwww\n", 17),  # the same two rooms with a doorway
        ("wwwww\nw   w\nwww w\nw   w\nw www\nw   w\nwwwww\n", 11),  # a winding corridor
        ("    w   \n    w   \n        \n", 22),  # trailing spaces are free cells; no outer wall drawn
        ("w w\r\n   \r\n", 4),  # CRLF line ends
        ("w w\n   ", 4),  # no final newline
        (" ", 1),
    ],
)
def test_parse_layout_connected_layout_accepted(text, n_states):
    layout = parse_layout(text)
    assert layout.n_states == n_states
    assert layout.walls.shape == (len(text.splitlines()), len(text.splitlines()[0]))


def test_load_layout_file_errors_name_the_file(tmp_path):
    path = tmp_path / "bad.txt"
    path.write_text(RAGGED)
    with pytest.raises(ConfigError) as info:
        load_layout("file", path)
    assert str(info.value).startswith(f"{path}: line 3, column 11: line 3 has 10 columns, line 1 has 11")
    path.write_text(TWO_ROOMS_NO_DOOR)
    with pytest.raises(ConfigError) as info:
        load_layout("file", path)
    assert str(info.value).startswith(f"{path}: free cell at line 2, column 7 cannot be reached")


def test_parse_layout_all_free_row():
    """A row of free cells only is a valid row (cells outside the grid count as walls)."""
    layout = parse_layout("    ")
    assert (layout.height, layout.width, layout.n_states) == (1, 4, 4)


def test_parse_layout_trailing_free_row_kept():
    layout = parse_layout("w  \n   \n")
    assert layout.walls.shape == (2, 3)
    assert layout.n_states == 5


def test_parse_layout_trailing_blank_lines_ignored():
    layout = parse_layout("w w\n\n\n")
    assert layout.walls.shape == (1, 3)
    assert layout.n_states == 1


def test_parse_layout_unknown_character_names_line_and_column():
    with pytest.raises(ConfigError, match=r"mylayout: line 2, column 3: unknown character 'x'"):
        parse_layout("www\nw xw\nwww", source="mylayout")


def test_parse_layout_tab_is_unknown():
    with pytest.raises(ConfigError, match=r"line 1, column 2"):
        parse_layout("w\tw")


@pytest.mark.parametrize("text", ["www\nwww\n", "w", "wwww\nwwww\n"])
def test_parse_layout_no_free_cell(text):
    with pytest.raises(ConfigError, match="no free cell"):
        parse_layout(text)


@pytest.mark.parametrize("text", ["", "\n", "\n\n\n"])
def test_parse_layout_empty(text):
    with pytest.raises(ConfigError, match="empty"):
        parse_layout(text)


def test_load_layout_unknown_name():
    with pytest.raises(ConfigError, match=r"env\.name.*'nope'"):
        load_layout("nope")


def test_load_layout_missing_file(tmp_path):
    missing = tmp_path / "absent.txt"
    with pytest.raises(ConfigError, match="env.layout_file") as info:
        load_layout("file", missing)
    assert str(missing) in str(info.value)


def test_load_layout_file_without_path():
    with pytest.raises(ConfigError, match="env.layout_file"):
        load_layout("file", None)


def test_load_layout_unreadable_file(tmp_path):
    bad = tmp_path / "binary.txt"
    bad.write_bytes(b"\xff\xfe\x00w")
    with pytest.raises(InputError, match=str(bad)):
        load_layout("file", bad)


def test_load_layout_custom_file(tmp_path):
    path = tmp_path / "tiny.txt"
    path.write_text("wwwww\nw  ww\nw   w\nwwwww\n")
    layout = load_layout("file", path)
    assert (layout.height, layout.width, layout.n_states) == (4, 5, 5)
    np.testing.assert_array_equal(layout.cells, [[1, 1], [1, 2], [2, 1], [2, 2], [2, 3]])
    # errors in the file name the file
    path.write_text("w?w\n")
    with pytest.raises(ConfigError, match=rf"{path}: line 1, column 2"):
        load_layout("file", str(path))


def test_load_example_layout_file():
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "layouts" / "example.txt"
    if not example.is_file():
        pytest.skip("layouts/example.txt not present")
    layout = load_layout("file", example)
    assert layout.n_states == int((~layout.walls).sum()) > 0


ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "layout, message",
    [
        (
            RAGGED,
            "layouts/bad.txt: line 3, column 11: line 3 has 10 columns, line 1 has 11 "
            "(rows must all be the same length)",
        ),
        (
            TWO_ROOMS_NO_DOOR,
            "layouts/bad.txt: free cell at line 2, column 7 cannot be reached from the free cell "
            "at line 2, column 2 (every free cell must reach every other)",
        ),
    ],
    ids=["ragged", "unreachable"],
)
@pytest.mark.slow  # trains to convergence or starts a process: the full tier only
def test_env_stage_refuses_bad_layout_file_with_one_error_line(tmp_path, layout, message):
    """stages/env.py with env.name file and a bad layouts/ file: exit 2, one ``error:`` line, nothing written."""
    (tmp_path / "layouts").mkdir()
    (tmp_path / "layouts" / "bad.txt").write_text(layout)
    params = {"env": {"name": "file", "layout_file": "layouts/bad.txt", "gamma": 0.9}}
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    outputs = {
        "--states": "data/env/states.parquet",
        "--dynamics": "data/env/dynamics.parquet",
        "--observations": "data/env/observations.parquet",
    }
    args = ["--params", str(tmp_path / "params.yaml")]
    for opt, rel in outputs.items():
        args += [opt, str(tmp_path / rel)]
    pythonpath = os.pathsep.join(filter(None, [str(ROOT / "stages"), str(ROOT / "src"), os.environ.get("PYTHONPATH")]))
    env = {**os.environ, "PYTHONPATH": pythonpath, "MPLBACKEND": "Agg"}
    before = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*"))
    proc = subprocess.run(
        [sys.executable, str(ROOT / "stages" / "env.py"), *args],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=180,
    )
    detail = f"exit status {proc.returncode}\nstderr:\n{proc.stderr}\nstdout:\n{proc.stdout}"
    assert "Traceback" not in proc.stderr, detail
    assert proc.returncode == 2, detail
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), detail
    assert lines[0] == f"error: {message}", detail
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")) == before  # nothing written


# --------------------------------------------------------------------------- environment

SMALL_LAYOUT = "wwwww\nw   w\nw w w\nw   w\nwwwww\n"


@pytest.fixture(scope="module")
def registered():
    register_envs()
    register_envs()  # idempotent
    return ENV_IDS


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env_registered(registered, env_id):
    env = gym.make(env_id)
    try:
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


@pytest.mark.parametrize("text", [SMALL_LAYOUT, "w  w", "w ww\n   w\nw  w", FOUR_ROOMS])
def test_check_env_custom_layout(text):
    check_env(GridWorldEnv(parse_layout(text), gamma=0.8), skip_render_check=True)


def test_registered_env_is_four_rooms(registered):
    env = gym.make("uvfa/FourRooms-v0")
    assert env.observation_space["state"].n == 68
    assert env.action_space.n == 4
    env.close()


@pytest.mark.parametrize("gamma", [0.0, 1.0, -0.5, 1.5])
def test_env_bad_gamma(gamma):
    with pytest.raises(ConfigError, match="env.gamma"):
        GridWorldEnv("four_rooms", gamma=gamma)


def _rollout(seed, actions):
    env = GridWorldEnv("four_rooms")
    obs, info = env.reset(seed=seed)
    out = [(obs["state"], obs["goal"], info["row"], info["col"])]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(int(a))
        out.append((obs["state"], obs["goal"], reward, terminated, truncated))
        if terminated:
            obs, info = env.reset()
            out.append(("reset", obs["state"], obs["goal"]))
    return out


def test_equal_seeds_equal_rollouts():
    actions = np.random.default_rng(5).integers(4, size=300)
    assert _rollout(3, actions) == _rollout(3, actions)
    starts = {_rollout(seed, [])[0][:2] for seed in range(20)}
    assert len(starts) > 1  # different seeds give different episodes


def test_random_reset_start_differs_from_goal():
    env = GridWorldEnv("four_rooms")
    seen_goals = set()
    for seed in range(200):
        obs, _ = env.reset(seed=seed)
        assert obs["state"] != obs["goal"]
        assert 0 <= obs["state"] < 68 and 0 <= obs["goal"] < 68
        seen_goals.add(obs["goal"])
    assert len(seen_goals) > 30


def test_reset_options_honoured(four_rooms):
    env = GridWorldEnv("four_rooms")
    obs, info = env.reset(seed=0, options={"goal": 10, "state": 42})
    assert obs == {"state": 42, "goal": 10}
    r, c = four_rooms.cells[42]
    assert (info["row"], info["col"]) == (r, c)
    assert info["discount"] == pytest.approx(0.9)
    obs, _ = env.reset(options={"goal": np.int64(5)})
    assert obs["goal"] == 5 and obs["state"] != 5


@pytest.mark.parametrize("options", [{"goal": 68}, {"goal": -1}, {"state": 1.0}, {"state": "3"}])
def test_reset_bad_options(options):
    env = GridWorldEnv("four_rooms")
    with pytest.raises(ValueError):
        env.reset(options=options)


def test_reward_and_termination_on_entering_goal(four_rooms):
    env = GridWorldEnv("four_rooms")
    idx = four_rooms.state_index()
    goal = int(idx[1, 3])
    env.reset(options={"goal": goal, "state": int(idx[1, 1])})
    obs, reward, terminated, truncated, _ = env.step(RIGHT)  # (1, 1) -> (1, 2)
    assert obs["state"] == idx[1, 2]
    assert (reward, terminated, truncated) == (0.0, False, False)
    obs, reward, terminated, truncated, _ = env.step(UP)  # into the wall: stays at (1, 2)
    assert obs["state"] == idx[1, 2]
    assert (reward, terminated, truncated) == (0.0, False, False)
    obs, reward, terminated, truncated, _ = env.step(RIGHT)  # (1, 2) -> (1, 3) = goal
    assert obs["state"] == goal
    assert (reward, terminated, truncated) == (1.0, True, False)
    assert isinstance(reward, float) and isinstance(terminated, bool)


def test_step_at_goal_into_wall_counts_as_reaching_it(four_rooms):
    env = GridWorldEnv("four_rooms")
    goal = int(four_rooms.state_index()[1, 1])
    env.reset(options={"goal": goal, "state": goal})
    _, reward, terminated, _, _ = env.step(UP)
    assert (reward, terminated) == (1.0, True)


def test_walking_to_goal_collects_exactly_one_reward(four_rooms):
    env = GridWorldEnv("four_rooms")
    idx = four_rooms.state_index()
    goal = int(idx[8, 5])  # the bottom doorway
    env.reset(options={"goal": goal, "state": int(idx[6, 1])})
    rewards = []
    for a in [DOWN, DOWN, RIGHT, RIGHT, RIGHT, RIGHT]:
        _, reward, terminated, _, _ = env.step(a)
        rewards.append((reward, terminated))
    assert rewards == [(0.0, False)] * 5 + [(1.0, True)]


@pytest.mark.parametrize("action", [4, -1, 1.5, "up", None])
def test_invalid_action_raises(action):
    env = GridWorldEnv("four_rooms")
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(action)


def test_numpy_action_accepted():
    env = GridWorldEnv("four_rooms")
    env.reset(options={"goal": 0, "state": 1})
    obs, reward, terminated, _, _ = env.step(np.int64(LEFT))
    assert obs["state"] == 0 and reward == 1.0 and terminated


def test_render_ansi(four_rooms):
    env = GridWorldEnv("four_rooms", render_mode="ansi")
    env.reset(options={"goal": 0, "state": 67})
    text = env.render()
    lines = text.splitlines()
    assert len(lines) == 11 and all(len(line) == 11 for line in lines)
    assert lines[1][1] == "G" and lines[9][9] == "A"
    assert GridWorldEnv("four_rooms").render() is None
