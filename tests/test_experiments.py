"""Experiment cells: reproducible rows, sane numbers on tiny budgets, and param validation."""

from __future__ import annotations

import numpy as np
import pytest

from uvfa.core.config import from_mapping
from uvfa.core.errors import ConfigError
from uvfa.core.truth import value_iteration
from uvfa.envs.gridworld import grid_mdp, load_layout
from uvfa.envs.world import World
from uvfa.experiments import completion
from uvfa.experiments import four_rooms as E
from uvfa.experiments.registry import Truth


@pytest.fixture(scope="module")
def world():
    """(layout, mdp, q_star, World) of four-rooms, the World as the cell stage makes it (registry.Truth.world)."""
    layout = load_layout("four_rooms")
    mdp = grid_mdp(layout, 0.9)
    q = value_iteration(mdp, np.arange(layout.n_states))
    return layout, mdp, q, Truth(layout, mdp, q).world


def test_four_rooms_world_is_a_world_with_the_cell_features(world):
    layout, mdp, _, w = world
    assert isinstance(w, World) and w.kind == "gridworld" and w.mdp is mdp and w.n_states == layout.n_states
    onehot, coords = w.features("onehot"), w.features("coords")
    assert onehot.dtype == coords.dtype == np.float32
    s = 14  # by hand: row-major over the 11 x 11 grid's free cells
    row, col = layout.cells[s]
    want = np.zeros(121, dtype=np.float32)
    want[row * 11 + col] = 1.0
    np.testing.assert_array_equal(onehot[s], want)
    np.testing.assert_array_equal(coords[s], np.array([row / 10, col / 10], dtype=np.float32))


@pytest.mark.parametrize("method", ["svd_zero_fill", "optspace", "masked_sgd"])
def test_completion_rows_are_reproducible(world, method):
    _, mdp, q, _ = world
    a = completion.completion_rows("fig5_rank", q, mdp, 3, 0.5, 2, method, 5, 0.05)
    b = completion.completion_rows("fig5_rank", q, mdp, 3, 0.5, 2, method, 5, 0.05)
    assert a == b
    assert [r["method"] for r in a] == [method, "svd_full"] * 2
    assert {r["seed"] for r in a} == {0, 1}


def test_full_rank_svd_bound_is_exact(world):
    _, mdp, q, _ = world
    rows = completion.completion_rows("fig6_sparsity", q, mdp, 68, 0.0, 1, "svd_zero_fill", 5, 0.05)
    bound = [r for r in rows if r["method"] == "svd_full"][0]
    assert bound["mse_all"] < 1e-20
    assert bound["policy_quality"] == pytest.approx(1.0, abs=1e-9)
    assert np.isnan(bound["mse_hidden"])  # nothing hidden at sparsity 0


def test_rank_beyond_observed_degrees_of_freedom_is_refused(world):
    _, mdp, q, _ = world
    with pytest.raises(ConfigError, match=r"fig5_rank\.rank: .*degrees of freedom"):
        completion.completion_rows("fig5_rank", q, mdp, 60, 0.8, 1, "svd_zero_fill", 5, 0.05)


def test_fig4_factors_shapes_and_full_rank(world):
    layout, _, q, _ = world
    res = E.fig4_factors(E.Fig4Config(rank=3, goals=5), q, layout)
    assert res["goals"].tolist() == [0, 17, 34, 50, 67]
    assert res["v_star"].shape == res["v_rank"].shape == (5, 68)
    assert res["factors"].shape == (68, 3)
    full = E.fig4_factors(E.Fig4Config(rank=68, goals=2), q, layout)
    np.testing.assert_allclose(full["v_rank"], full["v_star"], atol=1e-10)


def test_fig7_cell_reproducible(world):
    _, _, q, w = world
    cfg = E.Fig7Config(seeds=1, hidden=16)
    a, b = E.fig7_cell(cfg, q, w, 100), E.fig7_cell(cfg, q, w, 100)
    assert a == b and a[0]["steps"] == 5 and a[0]["samples"] == 100


def test_fig8_cell_reproducible_and_tests_on_the_fourth_room(world):
    layout, _, q, w = world
    cfg = E.Fig8Config(steps=30, hidden=16, fine_tune_steps=10)
    (row_a,), pic_a = E.fig8_cell(cfg, q, w, 4)
    (row_b,), pic_b = E.fig8_cell(cfg, q, w, 4)
    assert row_a == row_b
    np.testing.assert_array_equal(pic_a["q_hat"], pic_b["q_hat"])
    assert (layout.cells[pic_a["goals"]] >= 6).all()  # test goals lie in the bottom-right room
    assert pic_a["q_hat"].shape == (3, 68, 4)


@pytest.mark.parametrize("method", E.FIG3_METHODS)
def test_fig3_cell_rows_reproducible(world, method):
    _, _, q, w = world
    cfg = E.Fig3Config(seeds=1, steps=40, eval_every=20, hidden=16)
    rows_a, times_a = E.fig3_cell(cfg, q, w, method)
    rows_b, _ = E.fig3_cell(cfg, q, w, method)
    assert rows_a == rows_b
    assert [r["step"] for r in rows_a] == [20, 40]
    assert [t["step"] for t in times_a] == [20, 40] and all(t["seconds"] >= 0 for t in times_a)


@pytest.mark.parametrize(
    "section, values, param",
    [
        ("fig5_rank", {"ranks": [0, 1]}, "fig5_rank.ranks"),
        ("fig5_rank", {"sparsity": 1.0}, "fig5_rank.sparsity"),
        ("fig5_rank", {"method": "nmf"}, "fig5_rank.method"),
        ("fig5_rank", {"ranks": [1, 1]}, "fig5_rank.ranks"),
        ("fig6_sparsity", {"sparsities": [0.2, 1.2]}, "fig6_sparsity.sparsities"),
        ("fig7_interpolation", {"goal_features": "pixels"}, "fig7_interpolation.goal_features"),
        ("fig7_interpolation", {"train_goal_fraction": 0.0}, "fig7_interpolation.train_goal_fraction"),
        ("fig8_extrapolation", {"arch": "concat"}, "fig8_extrapolation.arch"),
        ("fig8_extrapolation", {"fine_tune_steps": -1}, "fig8_extrapolation.fine_tune_steps"),
        ("fig3_learning_curves", {"methods": ["e2e_dot", "sgd"]}, "fig3_learning_curves.methods"),
        ("fig3_learning_curves", {"bogus": 1}, "fig3_learning_curves.bogus"),
    ],
)
def test_bad_experiment_params_name_the_param(section, values, param):
    with pytest.raises(ConfigError, match=param.replace(".", r"\.")):
        from_mapping({**completion.EXPERIMENTS, **E.EXPERIMENTS}[section], section, values)


def test_room_split_refuses_an_unknown_room(world):
    _, _, q, w = world
    with pytest.raises(ConfigError, match=r"fig8_extrapolation\.test_room"):
        E.fig8_cell(E.Fig8Config(test_room=7, steps=5, hidden=8), q, w, 0)


def test_rows_carry_the_params_that_made_them(world):
    _, mdp, q, w = world
    cfg = E.Fig7Config(seeds=1, hidden=16, lr=0.01)
    (row,) = E.fig7_cell(cfg, q, w, 100)
    assert row["lr"] == 0.01 and row["hidden"] == 16 and row["goal_features"] == "coords" and row["samples"] == 100
    assert "samples" in row and not isinstance(row["samples"], tuple)
    rows = completion.fig5_cell(completion.Fig5Config(seeds=1, method="svd_zero_fill", iterations=7), q, mdp, 2)
    assert all(r["iterations"] == 7 and r["rank"] == 2 and r["sparsity"] == 0.5 for r in rows)


def test_report_collects_only_the_listed_cells(tmp_path, monkeypatch):
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "stages"))
    import _common

    import report as experiment_report

    from uvfa.core.errors import InputError

    import _experiments

    cells = tmp_path / "cells"
    cells.mkdir()
    for r in (1, 2, 3):
        (cells / f"rank_{r}.csv").write_text("rank\n%d\n" % r)
    path = tmp_path / "params.yaml"
    path.write_text("fig5_rank:\n  ranks: [1, 3]\n")
    params = _common.load_params(path, _experiments.SECTIONS)
    values = _experiments.sweep_values(params, "fig5_rank")
    assert params.read == {"fig5_rank.ranks"}  # the report depends on the list alone
    assert [p.name for p in experiment_report.cell_paths(values, "fig5_rank", cells)] == ["rank_1.csv", "rank_3.csv"]
    (cells / "e2e_dot.csv").write_text("x\n")
    with pytest.raises(InputError, match=r"e2e_dot_timings\.csv: missing cell"):
        experiment_report.cell_paths(["e2e_dot"], "fig3_learning_curves", cells, suffix="_timings")
    path.write_text("fig5_rank:\n  ranks: []\n")
    with pytest.raises(ConfigError, match=r"fig5_rank\.ranks: must be a non-empty list"):
        _experiments.sweep_values(_common.load_params(path, _experiments.SECTIONS), "fig5_rank")
