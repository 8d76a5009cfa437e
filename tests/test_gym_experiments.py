"""The paper-figure experiments that take a world by name, on a registered gym world (goals as sets of states).

minigrid_empty_5x5 (uvfa.envs.world.GYM_WORLDS): Minigrid's Empty-5x5, turn left, turn right, forward; 34 states,
9 goals (cells). Each cell runs with tiny settings; its rows must be finite and count the world's goals, not its
states. Where psi reads the goal's observation on a world whose goals are states (section 4.2), it reads
``goal_set_features`` of the goal's cell here; an arch that shares phi's first layer with psi is refused in one line.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uvfa.core.errors import ConfigError
from uvfa.envs.world import GYM_WORLDS, NAMED_WORLDS, make_world
from uvfa.experiments import completion as C
from uvfa.experiments import curves as CU
from uvfa.experiments import extrapolation as X
from uvfa.experiments import factors as FA
from uvfa.experiments import interpolation as I
from uvfa.experiments.common import experiment_world

WORLD = "minigrid_empty_5x5"


def finite(rows, key: str) -> bool:
    return all(math.isfinite(r[key]) for r in rows)


def test_named_gym_worlds_are_registered_worlds():
    assert set(GYM_WORLDS) <= set(NAMED_WORLDS)
    world = make_world(WORLD, None, 0.9)
    assert (world.kind, world.n_states, world.n_goals) == ("gym", 34, 9)


@pytest.mark.parametrize("cell, cfg", [(C.fig5_cell, C.Fig5Config), (C.fig6_cell, C.Fig6Config)])
def test_completion_on_a_gym_world(cell, cfg):
    rows = cell(cfg(seeds=1, envs=(WORLD,), iterations=5), 2 if cell is C.fig5_cell else 0.3)
    assert rows and {r["env"] for r in rows} == {WORLD} and {r["form"] for r in rows} == {"V", "Q"}
    assert {r["n_goals"] for r in rows} == {9}
    assert finite(rows, "mse_hidden") and finite(rows, "policy_quality")


def test_fig4_factors_on_a_gym_world():
    res = FA.fig4_factors(FA.Fig4Config(env=WORLD, rank=3, goals=3))
    assert res["v_star"].shape == (3, 34) and res["factors"].shape == (34, 3)
    assert not res["map"].moves and res["map"].n_states == 9
    with pytest.raises(ConfigError, match=r"^fig4_factors\.rank: must lie in \[1, 9\]"):
        FA.fig4_factors(FA.Fig4Config(env=WORLD, rank=10))


def test_fig7_interpolation_on_a_gym_world():
    cfg = I.Fig7Config(env=WORLD, seeds=1, samples=(40,), rank=3, archs=("two_stream",))
    rows = I.fig7_cell(cfg, "two_stream")
    assert {r["form"] for r in rows} == {"V", "Q"}
    assert finite(rows, "mse_test") and finite(rows, "policy_quality_test")
    # the goal-blind floor and random are there to read the UVFA against
    assert all(r["floor_random_test"] == pytest.approx(0.0, abs=1e-12) for r in rows)


def test_fig3_learning_curves_on_a_gym_world():
    cfg = CU.Fig3Config(env=WORLD, seeds=1, steps=20, eval_every=10, rank=3)
    for method in CU.FIG3_METHODS:
        rows, timings = CU.fig3_cell(cfg, method)
        assert rows and finite(rows, "mse_test") and finite(rows, "policy_quality_test"), method


def test_a_goal_of_a_gym_world_is_its_cell_in_the_experiments_truth():
    """Q* of the experiments' world is over goals (9), and entering a goal's cell from any heading pays."""
    world = experiment_world("fig7_interpolation", WORLD, "", 0.9)
    q_star = world.q_star
    assert q_star.shape == (9, 34, 3)
    np.testing.assert_array_equal(world.goal_candidates(I.Fig7Config().lava_goals), np.arange(9))
    for s in range(world.n_states):
        for a in range(3):
            s2 = world.mdp.next_state[s, a]
            g = world.mdp.achieved[s2]
            if world.mdp.achieved[s] != g and world.mdp.gamma_ext[s] != 0:
                assert q_star[g, s, a] == 1.0


def test_a_bare_gym_world_and_a_shared_first_layer_are_refused_in_one_line():
    with pytest.raises(ConfigError, match=r"^fig7_interpolation\.env: 'gym' needs its env keys"):
        I.Fig7Config(env="gym")
    # partially_symmetric shares phi's first layer with psi: goals must be states (section 4.3)
    with pytest.raises(ConfigError, match=r"^fig8_extrapolation\.arch: partially_symmetric shares phi's first layer"):
        X.Fig8Config(env=WORLD)
    X.Fig8Config(env=WORLD, arch="two_stream")


def test_goal_rooms_are_the_layouts_rooms_a_lavaworlds_own_and_a_gym_goals_cells():
    from uvfa.envs.gridworld import parse_layout, rooms

    grid = make_world("four_rooms", None, 0.9)
    np.testing.assert_array_equal(grid.goal_rooms(), rooms(parse_layout(grid.text)))
    assert sorted(np.unique(grid.goal_rooms())) == [-1, 0, 1, 2, 3]  # four rooms and their doorways
    lava = make_world("two_rooms_7x7", None, 0.9)
    np.testing.assert_array_equal(lava.goal_rooms(), lava.cells[:, 0])
    doorkey = make_world("minigrid_doorkey_8x8", None, 0.9)  # a goal is a cell: its room is its cell's
    room = doorkey.goal_rooms()
    assert room.shape == (doorkey.n_goals,) == (31,)
    cells = doorkey.goal_cell(np.arange(31))
    assert set(cells[room == 0, 2]) <= set(range(1, 5))  # the room left of the wall (column 5)
    assert (cells[room == 1, 2] == 6).all()


def test_fig8_extrapolation_on_a_gym_world():
    """The held-out room of a gym world: psi reads goal_set_features of the goal's cell (a goal has no one
    observation); rows and the figure's table count goals, not states."""
    cfg = X.Fig8Config(
        env="minigrid_doorkey_8x8",
        arch="two_stream",
        test_room=1,
        steps=30,
        fine_tune_steps=0,
        rank=3,
        hidden=8,
        features=("coords", "observation"),
        goal_set_features="coords",
        figure_goals=2,
    )
    rows, values = X.fig8_cell(cfg, 0)
    assert [r["features"] for r in rows] == ["coords", "observation"]
    assert finite(rows, "policy_quality_test") and finite(rows, "policy_quality_train") and finite(rows, "mse_test")
    assert {r["goal_set_features"] for r in rows} == {"coords"}
    world = make_world("minigrid_doorkey_8x8", None, 0.9)
    assert set(values["goal"]) <= set(np.flatnonzero(world.goal_rooms() == 1))
    assert len(values["goal"]) == 1 * world.n_states * world.n_actions * 2  # 1 test goal, 2 settings
