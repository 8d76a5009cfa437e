"""Every paper-figure experiment takes any registered world by name, by the registry (uvfa.envs.world.WORLDS): the
LavaWorld ones run on four_rooms, which no list named, with tiny settings, and give finite scores; every section's
config takes a named gym world (goals as sets of states: tests/test_goal_set_*.py run them), refusing only the
settings that share phi's layers with psi."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from uvfa.core.errors import ConfigError
from uvfa.envs.world import NAME_BUILT_WORLDS, NAMED_WORLDS, STATE_GOAL_NAMES, WORLDS
from uvfa.experiments import bootstrapping as B
from uvfa.experiments import completion as C
from uvfa.experiments import factors as F
from uvfa.experiments import horde as H
from uvfa.experiments import transfer as T
from uvfa.experiments.registry import SECTIONS

WORLD = "four_rooms"


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def test_the_lists_are_the_registrys():
    assert set(NAME_BUILT_WORLDS) < set(NAMED_WORLDS) < set(WORLDS) and set(STATE_GOAL_NAMES) < set(WORLDS)
    assert not {"file", "lava_file", "gym"} & set(NAME_BUILT_WORLDS)
    for cfg in (H.Fig9Config, F.Fig2Config):
        cfg(env=WORLD)
        with pytest.raises(ConfigError, match=r"\.env: must be one of"):
            cfg(env="file")  # a name alone: no layout file here
    F.Fig2Config(env="minigrid_empty_5x5")
    C.Fig13Config(env="minigrid_empty_5x5")


#: each section's settings that a goal-set world needs (no layer of phi shared with psi), else its defaults
GOAL_SET_SETTINGS = {
    "lava_fig7_interpolation": {"archs": ("two_stream",)},
    "fig8_extrapolation": {"arch": "two_stream"},
    "fig9_horde": {"n_demons": 4, "test_goals": 4, "rank": 3},
    "fig11_bootstrap": {"models": ("literal", "da_unshared")},
    "fig12_transfer": {"arch": "two_stream"},
    "figD_embeddings": {"runs": ("minigrid_empty_5x5-ds_unshared", "minigrid_empty_5x5-q")},
    "baselines": {"runs": ("minigrid_empty_5x5-her_dqn",)},
}


@pytest.mark.parametrize("section", sorted(SECTIONS))
def test_every_section_takes_a_named_gym_world(section):
    """Every section of experiments/params.yaml takes a world whose goals are sets of states by name (its world
    field, or its runs); only the settings in GOAL_SET_SETTINGS differ from its defaults."""
    config = SECTIONS[section]
    fields = {f.name for f in dataclasses.fields(config)}
    world_field = next((name for name in ("env", "layout", "envs") if name in fields), None)
    values = dict(GOAL_SET_SETTINGS.get(section, {}))
    if world_field == "envs":
        values["envs"] = ("minigrid_empty_5x5",)
    elif world_field is not None:
        values[world_field] = "minigrid_empty_5x5"
    else:
        assert "runs" in values, f"{section}: no world field and no runs naming a world"
    config(**values)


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


def test_figd_runs_on_any_named_world():
    from uvfa.experiments import reachability as R

    assert R.parse_run("four_rooms-ds_shared") == ("four_rooms", "ds_shared")
    assert R.parse_run("minigrid_empty_5x5-q") == ("minigrid_empty_5x5", "q")
    with pytest.raises(ConfigError, match=r"^figD_embeddings\.runs: ds_shared shares one network"):
        R.parse_run("minigrid_empty_5x5-ds_shared")  # phi = psi needs goals that are states
    cfg = R.FigDConfig(runs=("four_rooms-ds_shared",), seeds=1, steps=20, eval_every=10, hidden=8, history_steps=500)
    rows, extras = R.figD_cell(cfg, "four_rooms-ds_shared")
    assert extras["cells"].shape == (68, 3) and extras["projection"].shape == (1, 68, 2)
    assert rows[-1]["step"] == 20 and math.isfinite(rows[-1]["policy_quality"])
