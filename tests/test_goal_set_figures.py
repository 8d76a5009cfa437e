"""LavaWorld's Figs. 3 and 7 cells and the Figs. 2 and 13 single runs on a gym world whose goals are sets of states.

minigrid_empty_5x5 (uvfa.envs.world.GYM_WORLDS): 34 states, 9 goals (a goal the agent's cell whatever its heading).
Each runs with tiny settings and gives finite scores over the 9 goals; psi reads ``goal_set_features`` (onehot or
coords of the goal's cell) in lava_fig3 / lava_fig7; the partially symmetric model, which shares phi's first layer
with psi, is refused there in one line; the reports write their files, the maps drawing a goal at its cell.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
import torch

from uvfa.core.errors import ConfigError
from uvfa.experiments import completion as C
from uvfa.experiments import curves as CU
from uvfa.experiments import factors as F
from uvfa.experiments import interpolation as I
from uvfa.experiments.common import experiment_world

WORLD = "minigrid_empty_5x5"
S, G = 34, 9


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def finite(rows, *keys: str) -> bool:
    return all(math.isfinite(r[k]) for r in rows for k in keys)


@pytest.mark.parametrize("kind", ["onehot", "coords"])
def test_lava_fig3_cells_on_a_goal_set_world(kind):
    cfg = CU.LavaFig3Config(env=WORLD, seeds=1, steps=10, eval_every=10, rank=3, hidden=8, goal_set_features=kind)
    x_states, x_goals = cfg.inputs(experiment_world(cfg.section, WORLD, "", cfg.gamma))
    assert x_states.shape[0] == S and x_goals.shape == (G, 25 if kind == "onehot" else 2)
    for method in CU.FIG3_METHODS:
        rows, timings = CU.fig3_cell(cfg, method)
        assert rows and len(rows) == len(timings) and {r["form"] for r in rows} == {"V", "Q"}
        assert {(r["n_train_goals"], r["n_test_goals"]) for r in rows} == {(4, 5)}, method
        assert {r["goal_set_features"] for r in rows} == {kind}
        assert finite(
            rows, "loss", "mse_train", "mse_test", "mse_q_test", "policy_quality_train", "policy_quality_test"
        )


@pytest.mark.parametrize("kind", ["onehot", "coords"])
def test_lava_fig7_cell_on_a_goal_set_world(kind):
    cfg = I.LavaFig7Config(
        env=WORLD, seeds=1, rank=3, hidden=8, archs=("two_stream",), fine_tune_steps=2, goal_set_features=kind
    )
    x_states, x_goals, state_kind, goal_kind = cfg.inputs(experiment_world(cfg.section, WORLD, "", cfg.gamma), "")
    assert (state_kind, goal_kind) == ("observation", kind) and len(x_states) == S and len(x_goals) == G
    rows = I.lava_fig7_cell(cfg, 40)
    assert [(r["arch"], r["form"]) for r in rows] == [("two_stream", "V"), ("two_stream", "Q")]
    assert {(r["n_train_goals"], r["n_test_goals"]) for r in rows} == {(4, 5)}
    assert finite(rows, "mse_train", "mse_test", "policy_quality_train", "policy_quality_test")


def test_lava_fig7_refuses_partially_symmetric_where_goals_are_sets():
    with pytest.raises(ConfigError, match=r"^lava_fig7_interpolation\.archs: partially_symmetric shares") as info:
        I.LavaFig7Config(env=WORLD)  # the default archs list it
    assert "\n" not in str(info.value)
    with pytest.raises(ConfigError, match=r"^lava_fig7_interpolation\.archs:"):
        I.LavaFig7Config(env="minigrid_fourrooms", archs=("partially_symmetric",))
    I.LavaFig7Config(archs=("partially_symmetric",))  # goals that are states: still taken
    # a config built around the check (object.__setattr__) is still refused by the cell, before any training
    cfg = I.LavaFig7Config(env=WORLD, archs=("two_stream",))
    object.__setattr__(cfg, "archs", ("two_stream", "partially_symmetric"))
    with pytest.raises(ConfigError, match=r"^lava_fig7_interpolation\.archs:"):
        I.lava_fig7_cell(cfg, 40)


def test_goal_set_features_is_checked():
    for cls in (CU.LavaFig3Config, I.LavaFig7Config):
        with pytest.raises(ConfigError, match=rf"^{cls.section}\.goal_set_features:"):
            cls(goal_set_features="observation")


def test_fig2_embeddings_and_report_on_a_goal_set_world(tmp_path):
    cfg = F.Fig2Config(env=WORLD, rank=5, tsne_iterations=250)
    res = F.fig2_embeddings(cfg)
    assert res["v_star"].shape == (S, G) and res["phi_hat"].shape == (S, 5) and res["psi_hat"].shape == (G, 5)
    assert res["goal_xy"].shape == (G, 2) and np.isfinite(res["goal_xy"]).all()
    assert res["goal_colours"].shape == (G, 4) and res["goal_cells"].shape == (G, 3) and not res["goal_lava"].any()
    # a state shares the colour of the goal it achieves (its cell); the goals one move apart are the 3x3 grid's
    np.testing.assert_array_equal(res["goal_colours"][res["achieved"]], res["colours"])
    assert len(res["goal_edges"]) == 12 and res["goal_edges"].max() < G
    # the goal square's states are terminal: V* rows of 0, left out of the state map as lava is
    assert res["left_out"].sum() == 2 and np.isnan(res["state_xy"][res["left_out"]]).all()
    assert np.isfinite(res["state_xy"][~res["left_out"]]).all()
    F.fig2_report(cfg, tmp_path)
    table = pd.read_csv(tmp_path / "results.csv")
    assert len(table) == S and set(table["goal"]) == set(range(G))
    np.testing.assert_allclose(table["psi0"], res["psi_hat"][res["achieved"], 0])
    assert (tmp_path / "fig2_embeddings.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("form", ["V", "Q"])
def test_fig13_completion_and_report_on_a_goal_set_world(tmp_path, form):
    cfg = C.Fig13Config(env=WORLD, form=form, rank=3, iterations=5)
    res = C.fig13_completion(cfg)
    rows = S * (3 if form == "Q" else 1)
    assert res["matrix"].shape == res["mask"].shape == (rows, G) and res["psi_hat"].shape == (G, 3)
    np.testing.assert_array_equal(res["goals"], np.arange(G))
    assert math.isfinite(res["policy_quality"]) and math.isfinite(res["mse_hidden"])
    C.fig13_report(cfg, tmp_path)
    table = pd.read_csv(tmp_path / "results.csv")
    assert len(table) == rows * G and set(table["goal"]) == set(range(G)) and table["state"].max() == S - 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["goals"] == G and summary["env"] == WORLD
    assert (tmp_path / "fig13_completion.png").read_bytes()[:4] == b"\x89PNG"


def test_fig13_takes_any_registered_world_and_keeps_the_layout_file_rule():
    C.Fig13Config(env="minigrid_fourrooms")
    C.Fig13Config(env="four_rooms")
    with pytest.raises(ConfigError, match=r"^fig13_completion\.layout_file:"):
        C.Fig13Config(env="lava_file", layout_file="")
    with pytest.raises(ConfigError, match=r"^fig13_completion\.env: 'gym' needs its env keys"):
        C.Fig13Config(env="gym")
