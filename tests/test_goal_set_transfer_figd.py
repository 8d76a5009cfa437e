"""Fig. 12 (``fig12_transfer``, ``fig12_bootstrap``) and supplement D (``figD_embeddings``) on a registered gym world
whose goals are sets of states.

minigrid_empty_5x5 (uvfa.envs.world.GYM_WORLDS): 34 states (cell x heading), 9 goals (cells); phi reads the env's
observation (151 inputs), psi ``goal_set_features`` of the goal's cell (onehot: 25, coords: 2). Each cell runs with
tiny settings, gives finite scores and counts the 9 goals; the options that share phi with psi are refused in one
line naming their param.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from uvfa.core.errors import ConfigError
from uvfa.core.goals import split_goals
from uvfa.envs.world import make_world
from uvfa.experiments import reachability as R
from uvfa.experiments import transfer as T

WORLD = "minigrid_empty_5x5"
N_GOALS, N_STATES = 9, 34
GOAL_INPUTS = {"onehot": 25, "coords": 2}


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def finite(rows, *keys: str) -> bool:
    return bool(rows) and all(math.isfinite(r[k]) for r in rows for k in keys)


# --- fig12_transfer ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("form, goal_set_features", [("V", "onehot"), ("Q", "coords")])
def test_fig12_transfer_on_a_gym_world(form, goal_set_features):
    cfg = T.Fig12Config(
        env=WORLD,
        arch="two_stream",
        form=form,
        goal_set_features=goal_set_features,
        seeds=(0,),
        pretrain_steps=10,
        max_samples=100,
        rank=3,
        hidden=8,
        batch_size=10,
    )
    rows, saved = T.fig12_cell(cfg, 0)
    assert {r["method"] for r in rows} == {"transfer", "scratch"}
    assert {r["goal_set_features"] for r in rows} == {goal_set_features}
    assert {r["n_train_goals"] + r["n_test_goals"] for r in rows} == {N_GOALS}
    assert finite(rows, "policy_quality_test", "mse_test", "policy_quality_train", "floor_goal_blind_test")
    assert tuple(saved["phi.0.weight"].shape)[1] == 151  # phi: the observation
    assert tuple(saved["psi.0.weight"].shape)[1] == GOAL_INPUTS[goal_set_features]  # psi: the goal's cell


def test_fig12_transfer_refuses_a_shared_first_layer_at_config_time():
    with pytest.raises(ConfigError, match=r"^fig12_transfer\.arch: partially_symmetric shares phi's first layer"):
        T.Fig12Config(env=WORLD)  # the default arch
    T.Fig12Config(env=WORLD, arch="two_stream").validate()
    T.Fig12Config(arch="partially_symmetric").validate()  # goals are states: as before


# --- fig12_bootstrap ---------------------------------------------------------------------------------------------


def test_fig12_bootstrap_on_a_gym_world():
    cfg = T.Fig12BootstrapConfig(
        layout=WORLD,
        seeds=(0,),
        pretrain_steps=10,
        max_samples=200,
        rank=3,
        hidden=8,
        history_steps=300,
        episode_length=30,
        batch_size=4,
        goal_batch=100,  # every test goal each update: samples count them
    )
    rows, saved = T.fig12_bootstrap_cell(cfg, 1)
    _, test = split_goals(N_GOALS, cfg.train_goal_fraction, np.random.default_rng([1, 12]), "x")
    assert 0 < len(test) < N_GOALS
    assert {r["samples"] for r in rows} >= {0, rows[-1]["steps"] * cfg.batch_size * len(test)}
    assert all(r["samples"] == r["steps"] * cfg.batch_size * len(test) for r in rows)
    assert finite(rows, "policy_quality_test", "mse_test", "policy_quality_train", "mse_train")
    assert tuple(saved["psi.0.weight"].shape)[1] == GOAL_INPUTS["onehot"]


def test_fig12_bootstrap_concat_with_coords_on_a_gym_world():
    cfg = T.Fig12BootstrapConfig(
        layout=WORLD,
        arch="concat",
        goal_set_features="coords",
        seeds=(0,),
        pretrain_steps=5,
        max_samples=20,
        hidden=8,
        history_steps=200,
        episode_length=20,
    )
    rows, _ = T.fig12_bootstrap_cell(cfg, 0)
    assert finite(rows, "policy_quality_test", "mse_test")


def test_fig12_bootstrap_refuses_a_shared_first_layer_at_config_time():
    with pytest.raises(ConfigError, match=r"^fig12_bootstrap\.arch: partially_symmetric shares phi's first layer"):
        T.Fig12BootstrapConfig(layout=WORLD, arch="partially_symmetric")
    T.Fig12BootstrapConfig(arch="partially_symmetric").validate()


# --- figD_embeddings ---------------------------------------------------------------------------------------------


def figd(run: str, **kw) -> R.FigDConfig:
    settings = dict(seeds=1, steps=10, eval_every=5, hidden=8, rank=3, history_steps=300, episode_length=30)
    return R.FigDConfig(runs=(run,), **{**settings, **kw})


@pytest.mark.parametrize("model", ["ds_unshared", "da_unshared", "q"])
def test_figd_unshared_models_on_a_gym_world(model):
    run = f"{WORLD}-{model}"
    assert R.parse_run(run) == (WORLD, model)
    cfg = figd(run, batch_size=3, goal_batch=100)  # every goal each update
    rows, extras = R.figD_cell(cfg, run)
    assert [r["step"] for r in rows] == [0, 5, 10]
    assert [r["samples"] for r in rows] == [0, 5 * 3 * N_GOALS, 10 * 3 * N_GOALS]
    assert finite(rows, "policy_quality", "mse") and math.isfinite(rows[-1]["plane_r2"])
    assert extras["cells"].shape == (N_STATES, 3) and extras["projection"].shape == (1, N_STATES, 2)
    frame = R.figD_cell_result(cfg, run).extras["extras"]
    assert len(frame) == N_STATES


def test_figd_goal_inputs_of_a_gym_world():
    world = make_world(WORLD, None, 0.9)
    goals = world.goal_candidates()
    for kind, inputs in (("onehot", "raw"), ("coords", "standardised")):
        cfg = figd(f"{WORLD}-q", goal_set_features=kind, inputs=inputs)
        x = R.figd_inputs(world, cfg)
        x_goals = R.figd_goal_inputs(world, cfg, x, goals)
        assert x.shape == (N_STATES, 151) and x_goals.shape == (N_GOALS, GOAL_INPUTS[kind])
        assert x_goals.dtype == np.float32
        if inputs == "raw":
            np.testing.assert_array_equal(x_goals, world.goal_features(kind, goals))
        else:
            np.testing.assert_allclose(x_goals.mean(axis=0), 0.0, atol=1e-6)
    rows, _ = R.figD_cell(figd(f"{WORLD}-q", goal_set_features="coords"), f"{WORLD}-q")
    assert finite(rows, "policy_quality")


@pytest.mark.parametrize("model", ["ds_shared", "da_shared"])
def test_figd_refuses_shared_models_on_a_gym_world(model):
    run = f"{WORLD}-{model}"
    pattern = rf"^figD_embeddings\.runs: {model} shares one network between phi and psi"
    with pytest.raises(ConfigError, match=pattern):
        R.parse_run(run)
    with pytest.raises(ConfigError, match=pattern):
        R.FigDConfig(runs=("four_rooms-ds_shared", run))  # at config time, whatever the other runs
    assert R.parse_run(f"four_rooms-{model}") == ("four_rooms", model)
