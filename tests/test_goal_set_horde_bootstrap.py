"""Fig. 9 (the Horde, uvfa.experiments.horde) and Fig. 11 (direct bootstrapping, uvfa.experiments.bootstrapping) on a
world whose goals are sets of states: minigrid_empty_5x5 (34 states, 9 goals, a goal the agent's cell whatever its
heading). psi reads ``goal_set_features``; the history carries each s_{t+1}'s achieved goal (history_for,
horde_stage); the Fig. 11 models that share phi with psi are refused. Tiny settings."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from uvfa.core.errors import ConfigError
from uvfa.envs.world import make_world
from uvfa.experiments import bootstrapping as B
from uvfa.experiments import horde as H

WORLD = "minigrid_empty_5x5"
N_STATES, N_GOALS = 34, 9
TINY9 = dict(b1=(300,), seeds=1, b2=5000, b3_min=10, b3_max=20, b3_points=2, hidden=8, rank=3, n_demons=4)
TINY11 = dict(hidden=8, rank=3, history_steps=300, episode_length=30, seeds=1, steps=15)


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


@pytest.fixture(scope="module")
def world():
    return make_world(WORLD, None, 0.9)


def test_horde_stage_rewards_the_achieved_goal(world):
    """The demons' pseudo-reward compares goal indices with achieved(s_{t+1}): on every goal they reach Q*."""
    horde = H.horde_stage(world, np.arange(N_GOALS), 3000, 100000, 0.5, 50, 0)
    h = horde.history
    assert np.array_equal(h.next_goal, world.mdp.achieved[h.next_state])
    assert horde.q.shape == (N_GOALS, N_STATES, world.n_actions) and horde.matrix.shape == (3000, N_GOALS)
    assert np.abs(horde.q - world.q_star).max() < 1e-3


@pytest.mark.parametrize("kind", ["onehot", "coords"])
def test_fig9_horde_on_goal_set_world(kind):
    cfg = H.Fig9Config(env=WORLD, goal_set_features=kind, test_goals=N_GOALS - 4, **TINY9)
    rows = H.fig9_cell(cfg, 300)
    assert [r["b3"] for r in rows] == [10, 20]
    assert all(r["env"] == WORLD and r["goal_set_features"] == kind for r in rows)
    for name in (*H.METRIC_NAMES, "demon_mse_train", "coverage"):
        assert all(math.isfinite(r[name]) for r in rows), name


def test_fig9_counts_the_goals():
    """n_demons + test_goals may be every one of the 9 goals (not the 34 states), no more."""
    with pytest.raises(ConfigError, match=r"^fig9_horde\.test_goals: .* exceeds the 9 goals of minigrid_empty_5x5$"):
        H.Fig9Config(env=WORLD, n_demons=4, test_goals=6, rank=3)


def test_history_for_adds_achieved_goals(world):
    h = B.history_for(world, 200, 20, 3)
    assert np.array_equal(h.next_achieved, world.mdp.achieved[h.next_state])
    assert B.history_for(make_world("four_rooms", None, 0.9), 200, 20, 3).next_goal is None


def test_fig11_on_goal_set_world():
    cfg = B.Fig11Config(layout=WORLD, models=("literal", "da_unshared", "q"), **TINY11)
    rows = B.fig11_cell(cfg, 0.5)
    assert [r["model"] for r in rows] == ["literal", "da_unshared", "q"]
    for r in rows:
        assert r["layout"] == WORLD and r["goal_set_features"] == "onehot" and r["diverged_at"] == 0
        for key in ("policy_quality", "mse", "policy_quality_held_out", "mse_trained", "final_loss"):
            assert math.isfinite(r[key]), (r["model"], key)


def test_fig11_coords_and_compiled_on_goal_set_world():
    cfg = B.Fig11Config(
        layout=WORLD, models=("literal",), goal_set_features="coords", compiled=True, goal_batch=4, **TINY11
    )
    (row,) = B.fig11_cell(cfg, 0.3)
    assert row["goal_set_features"] == "coords" and math.isfinite(row["policy_quality_trained"])


@pytest.mark.parametrize(("kind", "width"), [("onehot", 25), ("coords", 2)])
def test_fig11_models_read_the_goals_inputs(kind, width):
    """psi takes the goal inputs' width (onehot of the 5 x 5 grid's cells, or (row, col)); phi the observation's."""
    cfg = B.Fig11Config(layout=WORLD, models=("literal", "da_unshared"), goal_set_features=kind, **TINY11)
    for name in cfg.models:
        model = B.fig11_model(cfg, name, 151, 3, 0, width)
        assert (model.n_state_in, model.n_goal_in) == (151, width)


@pytest.mark.parametrize("model", ["da_shared", "ds_shared"])
def test_fig11_refuses_shared_models(model):
    """The config refuses the models that share phi with psi on a goal-set world (so the params check stage does,
    before any cell runs), and takes them where goals are states."""
    with pytest.raises(ConfigError, match=rf"^fig11_bootstrap\.models: {model} share phi with psi"):
        B.Fig11Config(layout=WORLD, models=("literal", model), **TINY11)
    with pytest.raises(ConfigError, match=r"^fig11_bootstrap\.models: da_shared"):
        B.Fig11Config(layout=WORLD, **TINY11)  # the default models include da_shared
    B.Fig11Config(
        layout="four_rooms", models=("literal", model), **TINY11
    )  # goals are states: phi = psi reads the same


def test_fig11_refuses_partially_symmetric_literal():
    with pytest.raises(ConfigError, match=r"^fig11_bootstrap\.arch: partially_symmetric shares"):
        B.Fig11Config(layout=WORLD, models=("literal",), arch="partially_symmetric", **TINY11)
    for models, arch in ((("da_unshared",), "partially_symmetric"), (("literal",), "concat")):
        B.Fig11Config(layout=WORLD, models=models, arch=arch, **TINY11)  # arch matters to literal only
