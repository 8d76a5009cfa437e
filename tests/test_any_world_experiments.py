"""The experiments that took only LavaWorld names by a list of their own now take any registered world whose goals
are states, by the registry (uvfa.envs.world.BUILTIN_STATE_GOAL_NAMES): each runs on four_rooms, which no list
named, with tiny settings, and gives finite scores."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from uvfa.core.errors import ConfigError
from uvfa.envs.world import BUILTIN_STATE_GOAL_NAMES, STATE_GOAL_NAMES, WORLDS
from uvfa.experiments import bootstrapping as B
from uvfa.experiments import completion as C
from uvfa.experiments import factors as F
from uvfa.experiments import horde as H
from uvfa.experiments import transfer as T

WORLD = "four_rooms"


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def test_the_lists_are_the_registrys():
    assert set(BUILTIN_STATE_GOAL_NAMES) < set(STATE_GOAL_NAMES) < set(WORLDS)
    assert C.FIG13_ENVS == STATE_GOAL_NAMES
    for cfg in (H.Fig9Config, F.Fig2Config):
        cfg(env=WORLD)
        with pytest.raises(ConfigError, match=r"\.env: 'minigrid_empty_5x5' is a world whose goals are sets"):
            cfg(env="minigrid_empty_5x5")
    with pytest.raises(ConfigError, match=r"^fig9_horde\.env: must be one of"):
        H.Fig9Config(env="file")  # a name alone: no layout file here


def test_fig9_horde_on_four_rooms():
    rows = H.fig9_cell(H.Fig9Config(env=WORLD, b1=(300,), seeds=1, b2=20000, b3_min=10, b3_max=40, b3_points=3), 300)
    assert rows and all(math.isfinite(r["policy_quality_test"]) for r in rows)


def test_fig2_embeddings_on_four_rooms():
    res = F.fig2_embeddings(F.Fig2Config(env=WORLD, tsne_iterations=250))
    assert res["v_star"].shape == (68, 68) and res["state_xy"].shape == (68, 2)
    assert np.isfinite(res["phi_hat"]).all() and np.isfinite(res["goal_xy"]).all()


def test_fig13_completion_on_four_rooms():
    res = C.fig13_completion(C.Fig13Config(env=WORLD, iterations=5, rank=5))
    assert res["matrix"].shape == (68, 68) and math.isfinite(res["policy_quality"]) and math.isfinite(res["mse_hidden"])


@pytest.mark.parametrize("which", ["fig11", "fig12"])
def test_bootstrapping_on_four_rooms(which):
    tiny = dict(hidden=8, rank=3, history_steps=300, episode_length=30)
    if which == "fig11":
        rows = B.fig11_cell(B.Fig11Config(layout=WORLD, seeds=1, steps=15, models=("literal",), **tiny), 0.5)
        key = "policy_quality_held_out"
    else:
        rows, _ = T.fig12_bootstrap_cell(
            T.Fig12BootstrapConfig(layout=WORLD, seeds=(0,), pretrain_steps=15, max_samples=100, **tiny), 0
        )
        key = "policy_quality_test"
    assert rows and all(r["layout"] == WORLD and math.isfinite(r[key]) for r in rows)


def test_figd_runs_on_any_named_world_whose_goals_are_states():
    from uvfa.experiments import reachability as R

    assert R.parse_run("four_rooms-ds_shared") == ("four_rooms", "ds_shared")
    with pytest.raises(ConfigError, match=r"figD_embeddings\.runs: each run must be 'env/model' with env one of"):
        R.parse_run("minigrid_empty_5x5-ds_shared")  # goals are sets of states
    cfg = R.FigDConfig(runs=("four_rooms-ds_shared",), seeds=1, steps=20, eval_every=10, hidden=8, history_steps=500)
    rows, extras = R.figD_cell(cfg, "four_rooms-ds_shared")
    assert extras["cells"].shape == (68, 3) and extras["projection"].shape == (1, 68, 2)
    assert rows[-1]["step"] == 20 and math.isfinite(rows[-1]["policy_quality"])
