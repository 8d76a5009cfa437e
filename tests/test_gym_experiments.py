"""The paper-figure experiments that take a world by name, on a registered gym world (goals as sets of states).

minigrid_empty_5x5 (uvfa.envs.world.GYM_WORLDS): Minigrid's Empty-5x5, turn left, turn right, forward; 34 states,
9 goals (cells). Each cell runs with tiny settings; its rows must be finite and count the world's goals, not its
states. The experiments whose psi reads a goal's observation (LavaWorld's, section 4.2) refuse it in one line.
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


def test_the_lavaworld_experiments_refuse_a_gym_world_in_one_line():
    with pytest.raises(ConfigError, match=r"^lava_fig3_learning_curves\.env: 'minigrid_empty_5x5' is a world whose"):
        CU.LavaFig3Config(env=WORLD)
    with pytest.raises(ConfigError, match=r"^fig7_interpolation\.env: 'gym' needs its env keys"):
        I.Fig7Config(env="gym")
    with pytest.raises(ConfigError, match=r"^fig8_extrapolation\.env:"):
        X.Fig8Config(env=WORLD)
