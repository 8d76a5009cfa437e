"""Goals as sets of states in the core, the one world registry, and a gym world as a World (fast tier)."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

from uvfa.core.config import GYM_KEYS, EnvConfig
from uvfa.core.errors import ConfigError
from uvfa.core.goals import pseudo_discount, pseudo_reward
from uvfa.core.mdp import TabularMDP
from uvfa.core.policy import policy_quality
from uvfa.core.truth import goal_tables, value_iteration, value_iteration_numpy
from uvfa.data.experience import env_walk, random_walk, with_goals
from uvfa.envs.world import ENV_NAMES, WORLDS, check_world_name, load_world, make_world
from uvfa.learn.horde import draw_updates, train_horde, train_horde_loop

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "docs" / "examples"

# A hand-made world: a row of 4 states 0 - 1 - 2 - 3, actions 0 left, 1 right; states 2 and 3 achieve goal 1,
# states 0 and 1 goal 0; state 3 is externally terminal.
ROW = TabularMDP(
    next_state=np.array([[0, 1], [0, 2], [1, 3], [3, 3]]),
    gamma_ext=np.array([0.5, 0.5, 0.5, 0.0]),
    achieved=np.array([0, 0, 1, 1]),
)


def test_goal_sets_pseudo_reward_and_discount_by_hand():
    """R_g = 1 iff achieved(s') = g and gamma_ext(s) != 0; gamma_g(s) = 0 where achieved(s) = g."""
    assert pseudo_reward(ROW.goal_of(np.array([2, 3, 1])), 1, np.array([0.5, 0.0, 0.5])).tolist() == [1.0, 0.0, 0.0]
    assert pseudo_discount(ROW.goal_of(np.array([0, 1, 2, 3])), 1, ROW.gamma_ext).tolist() == [0.5, 0.5, 0.0, 0.0]
    assert ROW.n_goals == 2


def test_goal_sets_q_star_by_hand():
    """Goal 1 = {2, 3}: from 1, right enters 2 (reward 1); from 0, right then right: 0.5 * 1; left first costs one
    more factor 0.5; from 2 (in the goal: not a start, but it has values) right enters 3, also in the goal. Goal 0 =
    {0, 1}: from 2, left enters 1 (reward 1); from 3 (terminal) nothing pays."""
    q = value_iteration(ROW, np.array([0, 1]))
    assert q[1].tolist() == [[0.25, 0.5], [0.25, 1.0], [0.5, 1.0], [0.0, 0.0]]
    assert q[0, 2].tolist() == [1.0, 0.0]
    assert q[0, 3].tolist() == [0.0, 0.0]
    np.testing.assert_array_equal(q, value_iteration_numpy(ROW, np.array([0, 1])))


def test_policy_quality_starts_are_the_states_outside_the_goal():
    """Only states 0 and 1 start for goal 1 (2 and 3 achieve it): Q* itself scores 1 there."""
    q = value_iteration(ROW, np.array([1]))
    assert policy_quality(q, q, ROW, np.array([1]), 0.05).tolist() == [1.0]


def test_identity_goals_give_the_same_bits_as_goals_that_are_states():
    """achieved(s) = s everywhere is the paper's gridworld: every core result equal bit for bit."""
    world = make_world("four_rooms", None, 0.9)
    plain = world.mdp
    same = TabularMDP(plain.next_state, plain.gamma_ext, np.arange(plain.n_states))
    goals = np.arange(0, plain.n_states, 3)
    for a, b in zip(goal_tables(plain, goals), goal_tables(same, goals)):
        np.testing.assert_array_equal(a, b)
    q = value_iteration(plain, goals)
    np.testing.assert_array_equal(q, value_iteration(same, goals))
    noisy = q + np.random.default_rng(0).normal(0, 0.05, q.shape)
    np.testing.assert_array_equal(
        policy_quality(noisy, q, plain, goals, 0.05), policy_quality(noisy, q, same, goals, 0.05)
    )
    rng = np.random.default_rng(1)
    history = random_walk(plain, world, 500, 20, rng)
    t, g = draw_updates(len(history), len(goals), 5000, np.random.default_rng(2))
    a = train_horde(history, goals, plain.n_states, plain.n_actions, 0.5, t, g)
    b = train_horde(with_goals(history, same.achieved), goals, plain.n_states, plain.n_actions, 0.5, t, g)
    np.testing.assert_array_equal(a, b)


def test_horde_with_goal_sets_compiled_equals_the_loop():
    rng = np.random.default_rng(0)
    layout = type("Cells", (), {"cells": np.stack([np.zeros(4, int), np.arange(4)], axis=1)})()
    history = with_goals(random_walk(ROW, layout, 400, 10, rng), ROW.achieved)
    t, g = draw_updates(len(history), 2, 4000, np.random.default_rng(1))
    goals = np.array([0, 1])
    compiled = train_horde(history, goals, 4, 2, 0.5, t, g)
    np.testing.assert_array_equal(compiled, train_horde_loop(history, goals, 4, 2, 0.5, t, g))
    np.testing.assert_allclose(compiled, value_iteration(ROW, goals), atol=1e-6)


def test_bad_achieved_goals_are_refused():
    with pytest.raises(ValueError, match="achieved must be"):
        TabularMDP(ROW.next_state, ROW.gamma_ext, np.array([0, 1]))
    with pytest.raises(ValueError, match="number the goals"):
        TabularMDP(ROW.next_state, ROW.gamma_ext, np.array([0, 2, 2, 0]))


def test_the_registry_names_every_world_and_suggests_close_names():
    assert ENV_NAMES == tuple(WORLDS)
    assert {"four_rooms", "file", "lava_file", "gym", "two_rooms_10x10"} <= set(WORLDS)
    with pytest.raises(
        ConfigError, match=r"^env\.name: unknown environment 'four_room' \(did you mean 'four_rooms'\?\)"
    ):
        check_world_name("four_room")


def test_gym_keys_are_env_fields():
    assert set(GYM_KEYS) <= {f for f in EnvConfig.__dataclass_fields__}
    with pytest.raises(ConfigError, match=r"^env\.actions:"):
        EnvConfig(name="gym", actions=(0, 0))
    with pytest.raises(ConfigError, match=r"^env\.actions:"):
        EnvConfig(name="gym", actions=(-1,))


@pytest.fixture(scope="module")
def empty5():
    return load_world(EnvConfig(name="gym", id="MiniGrid-Empty-5x5-v0", actions=(0, 1, 2), gamma=0.9))


def test_a_minigrid_world_by_hand(empty5):
    """Empty-5x5: 3 x 3 free cells; 8 cells x 4 headings, and the goal square entered from 2 headings (terminal):
    34 states, 9 goals (cells); the reset state (1, 1) facing east turns left (north), right (south), forward to
    (1, 2)."""
    w = empty5
    assert (w.kind, w.n_states, w.n_goals, w.n_actions) == ("gym", 34, 9, 3)
    assert int((w.mdp.gamma_ext == 0).sum()) == 2
    assert tuple(w.cells[0, 1:]) == (1, 1) and int(w.dirs[0]) == 0
    left, right, forward = w.mdp.next_state[0]
    assert (tuple(w.cells[left, 1:]), int(w.dirs[left])) == ((1, 1), 3)
    assert (tuple(w.cells[right, 1:]), int(w.dirs[right])) == ((1, 1), 1)
    assert (tuple(w.cells[forward, 1:]), int(w.dirs[forward])) == ((1, 2), 0)
    # a goal is a cell: the states of one cell share it, and its cell is theirs
    for g in range(w.n_goals):
        members = np.flatnonzero(w.mdp.achieved == g)
        assert len({tuple(c) for c in w.cells[members].tolist()}) == 1
        assert tuple(w.goal_cell([g])[0]) == tuple(w.cells[members[0]])
    assert w.text.splitlines() == ["wwwww", "w   w", "w   w", "w   w", "wwwww"]


def test_gym_features_and_map(empty5):
    w = empty5
    onehot = w.features("onehot")
    np.testing.assert_array_equal(onehot, np.eye(34, dtype=np.float32))
    coords = w.features("coords")
    assert coords.shape == (34, 3)
    np.testing.assert_allclose(coords[:, 2], w.dirs / 3.0)
    goal_coords = w.goal_features("coords")
    assert goal_coords.shape == (9, 2) and len(np.unique(goal_coords, axis=0)) == 9
    assert w.goal_features("onehot").shape == (9, 25)
    with pytest.raises(ConfigError, match="goals that are states"):
        w.goal_features("observation")
    view = w.map_view()
    assert view.n_states == 9 and not view.moves
    values = np.arange(34, dtype=np.float64)
    projected = view.project(values)
    for p in range(9):
        np.testing.assert_allclose(projected[p], values[view.point_of_state == p].mean())
    assert (view.point_of_goal >= 0).all()


def test_env_walk_steps_the_real_env_with_random_walks_draws():
    """The real env, stepped from copies, gives the history the enumerated model gives with the same draws."""
    cfg = EnvConfig(name="gym", id="MiniGrid-Empty-5x5-v0", actions=(0, 1, 2), gamma=0.9)
    world = load_world(cfg)
    real = env_walk(cfg, 600, 25, np.random.default_rng(5))
    model = random_walk(world.mdp, world, 600, 25, np.random.default_rng(5))
    for name in ("state", "action", "next_state", "episode", "row", "col", "discount", "state_discount"):
        np.testing.assert_array_equal(getattr(real, name), getattr(model, name), err_msg=name)
    np.testing.assert_array_equal(real.next_state, world.mdp.next_state[real.state, real.action])


def test_the_docs_example_is_the_file_and_a_world():
    """docs/worlds.md shows docs/examples/lamp_corridor.py verbatim, and it is a world of 12 states and 6 goals."""
    doc = (ROOT / "docs" / "worlds.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", doc, flags=re.S)
    assert (EXAMPLES / "lamp_corridor.py").read_text() in blocks
    sys.path.insert(0, str(EXAMPLES))
    try:
        world = load_world(
            EnvConfig(
                name="gym",
                id="lamp_corridor:LampCorridor-v0",
                goal="lamp_corridor:cell",
                state_key="lamp_corridor:state",
            )
        )
    finally:
        sys.path.remove(str(EXAMPLES))
    assert (world.n_states, world.n_goals, world.n_actions) == (12, 6, 3)
    assert world.goal_values == tuple(repr(i) for i in range(6))
    assert int((world.mdp.gamma_ext == 0).sum()) == 1
    q = value_iteration(world.mdp, np.arange(6))
    # goal 5 (the last cell) from the reset state (cell 0, lamp off): 5 steps right, the 5th pays
    assert q[5, 0].max() == pytest.approx(0.9**4)


def test_preset_command_lists_every_key(tmp_path):
    import yaml

    from uvfa.cli import preset_command

    for path in sorted((ROOT / "presets").glob("*.yaml")):
        command = preset_command(str(path), path.stem)
        preset = yaml.safe_load(path.read_text())
        keys = [f"{s}.{k}" for s, values in preset.items() for k in values]
        sets = [command[i + 1].split("=", 1)[0] for i, c in enumerate(command) if c == "-S"]
        assert command[:5] == ["dvc", "exp", "run", "-n", path.stem] and sets == keys
        for i, c in enumerate(command):
            if c == "-S":
                section, _, rest = command[i + 1].partition(".")
                key, _, text = rest.partition("=")
                assert yaml.safe_load(text) == preset[section][key]
    # docs/worlds.md spells out the commands uvfa preset runs
    import shlex

    doc = (ROOT / "docs" / "worlds.md").read_text()
    for path in sorted((ROOT / "presets").glob("*.yaml")):
        assert shlex.join(preset_command(str(path), path.stem)) in doc.splitlines(), path.stem
    bad = tmp_path / "bad.yaml"
    bad.write_text("env: 3\n")
    with pytest.raises(ValueError, match="must be a mapping"):
        preset_command(str(bad), "bad")


def test_the_figure_experiments_refuse_what_they_cannot_take_with_one_line():
    from uvfa.experiments.interpolation import Fig7Config, LavaFig7Config

    # a gym world's goals are sets of states: psi cannot share phi's first layer (partially_symmetric, a default arch)
    with pytest.raises(ConfigError, match=r"^lava_fig7_interpolation\.archs: partially_symmetric shares phi's first"):
        LavaFig7Config(env="minigrid_fourrooms")
    LavaFig7Config(env="minigrid_fourrooms", archs=("two_stream",))
    with pytest.raises(ConfigError, match=r"^fig7_interpolation\.env: 'gym' needs its env keys"):
        Fig7Config(env="gym")


def _observation_table(path, state, index, value) -> None:
    from uvfa.data.io import write_parquet

    columns = {"state": np.asarray(state, np.int64), "index": np.asarray(index, np.int64)}
    columns["value"] = np.asarray(value, np.float32)
    write_parquet(path, columns, {"state": "state s", "index": "position", "value": "observation"}, {})


def test_gym_observations_read_back_the_long_table_and_refuse_a_gap(tmp_path):
    """uvfa.data.tables.read_gym_observations: (S, D) from the env stage's (state, index, value) rows in any order;
    no rows is None (env.observations: false); a missing or repeated entry names the file."""
    from uvfa.core.errors import InputError
    from uvfa.data.tables import read_gym_observations

    obs = np.arange(6, dtype=np.float32).reshape(3, 2) / 2
    s, i = np.meshgrid(np.arange(3), np.arange(2), indexing="ij")
    order = np.array([5, 0, 3, 1, 4, 2])
    path = tmp_path / "o.parquet"
    _observation_table(path, s.ravel()[order], i.ravel()[order], obs.ravel()[order])
    np.testing.assert_array_equal(read_gym_observations(str(path), 3, "states.parquet"), obs)
    _observation_table(path, [], [], [])
    assert read_gym_observations(str(path), 3, "states.parquet") is None
    _observation_table(path, [0, 0, 1, 1, 2, 2], [0, 1, 0, 1, 0, 0], obs.ravel())  # (2, 1) missing, (2, 0) twice
    with pytest.raises(InputError, match=r"o\.parquet: has missing or repeated \(state, index\) rows"):
        read_gym_observations(str(path), 3, "states.parquet")
    _observation_table(path, [0, 1, 2], [0, 0, 0], [0, 1, 2])
    with pytest.raises(InputError, match=r"o\.parquet: 3 rows, expected 4 states x 1 observation entries"):
        read_gym_observations(str(path), 4, "states.parquet")
    _observation_table(path, [0, 1, 7], [0, 0, 0], [0, 1, 2])
    with pytest.raises(InputError, match=r"o\.parquet"):
        read_gym_observations(str(path), 3, "states.parquet")
