"""Experiment cells: reproducible rows, sane numbers on tiny budgets, and param validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from uvfa.core.config import from_mapping
from uvfa.core.errors import ConfigError
from uvfa.core.goals import split_candidates
from uvfa.core.metrics import split_scores
from uvfa.core.truth import value_iteration
from uvfa.envs.gridworld import grid_mdp, load_layout
from uvfa.envs.world import World, grid_world
from uvfa.experiments import curves, extrapolation, interpolation
from uvfa.experiments import factors as FA
from uvfa.experiments.common import experiment_world, q_table, two_stage_start
from uvfa.experiments.registry import SECTIONS


@pytest.fixture(scope="module")
def world():
    """(layout, mdp, q_star, World) of four-rooms."""
    layout = load_layout("four_rooms")
    mdp = grid_mdp(layout, 0.9)
    q = value_iteration(mdp, np.arange(layout.n_states))
    return layout, mdp, q, grid_world(layout, mdp)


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


def test_fig4_factors_shapes_and_full_rank(world):
    layout, _, q, _ = world
    res = FA.fig4_factors(FA.Fig4Config(rank=3, goals=5))  # its own four-rooms world and Q*
    assert res["goals"].tolist() == [0, 17, 34, 50, 67]
    assert res["v_star"].shape == res["v_rank"].shape == (5, 68)
    np.testing.assert_array_equal(res["v_star"], q.max(axis=2)[res["goals"]])  # the fixture's Q*, bit for bit
    np.testing.assert_array_equal(res["map"].cells, layout.cells)
    assert res["factors"].shape == (68, 3)
    full = FA.fig4_factors(FA.Fig4Config(rank=68, goals=2))
    np.testing.assert_allclose(full["v_rank"], full["v_star"], atol=1e-10)
    with pytest.raises(ConfigError, match=r"fig4_factors\.rank: must lie in \[1, 68\], got 69"):
        FA.fig4_factors(FA.Fig4Config(rank=69))


def same_rows(a: list[dict], b: list[dict]) -> bool:
    """Equal rows, NaN equal to NaN (form Q rows have NaN lookahead floors)."""
    import pandas as pd

    return len(a) == len(b) and pd.DataFrame(a).equals(pd.DataFrame(b))


def test_v_form_two_stage_reproduces_v_star_at_full_rank(corridor):
    """By hand, gamma 0.9: entering the goal pays 1, so V*_g(s) = 0.9 ** (d(s, g) - 1) and V*_g(g) = 1 (a move
    into the wall re-enters g). The S x G matrix has rank 3: stage 1 is exact, stage 2 fits it."""
    from uvfa.learn.training import train_two_stage

    w = experiment_world("fig7_interpolation", "file", corridor, 0.9)
    v_star = np.array([[1.0, 1.0, 0.9], [1.0, 1.0, 1.0], [0.9, 1.0, 1.0]])  # [g, s]
    np.testing.assert_allclose(w.q_star.max(axis=2), v_star, atol=1e-12)
    x, goals = w.features("onehot"), np.arange(3)
    model, targets, generator = two_stage_start("two_stream", "V", x, x, w.q_star, goals, 3, 16, 0, w.mdp.n_actions)
    np.testing.assert_allclose(targets.phi @ targets.psi.T, v_star.T, atol=1e-12)  # M[s, g] = phi_s . psi_g
    assert targets.phi.shape == (3, 3) and model.form == "V"
    exact = split_scores(v_star, "V", w.q_star, w.mdp, {"train": goals}, 0.05)
    assert exact["mse_train"] == 0.0 and exact["policy_quality_train"] == pytest.approx(1.0, abs=1e-12)
    train_two_stage(model, x, targets.phi, x, targets.psi, 300, generator=generator, lr=0.01, eval_every=300)
    v_hat = q_table(model, x, x)
    assert v_hat.shape == (3, 3)  # (G, S): a V-form table
    np.testing.assert_allclose(v_hat, v_star, atol=1e-4)  # float32 networks
    learned = split_scores(v_hat, "V", w.q_star, w.mdp, {"train": goals}, 0.05)
    assert learned["policy_quality_train"] == pytest.approx(1.0, abs=1e-5) and learned["mse_train"] < 1e-8


def test_fig7_cell_rows_reproducible_per_seed_and_per_point():
    cfg = interpolation.Fig7Config(seeds=1, hidden=16, samples=(100, 300), forms=("V", "Q"))
    a, b = interpolation.fig7_cell(cfg, "two_stream"), interpolation.fig7_cell(cfg, "two_stream")
    assert same_rows(a, b)
    assert [(r["form"], r["samples"], r["steps"]) for r in a] == [
        ("V", 100, 5),
        ("V", 300, 15),
        ("Q", 100, 5),
        ("Q", 300, 15),
    ]
    assert (
        {r["arch"] for r in a} == {"two_stream"} and a[0]["state_input"] == "onehot" and a[0]["goal_input"] == "coords"
    )
    # a curve point is the same training as a run that stops there; a seed's rows do not depend on the others
    alone = interpolation.fig7_cell(
        interpolation.Fig7Config(seeds=1, hidden=16, samples=(100,), forms=("V",)), "two_stream"
    )
    keep = ("mse_train", "mse_test", "policy_quality_train", "policy_quality_test")
    assert {k: alone[0][k] for k in keep} == {k: a[0][k] for k in keep}
    two = interpolation.fig7_cell(
        interpolation.Fig7Config(seeds=2, hidden=16, samples=(100,), forms=("V",)), "two_stream"
    )
    assert {k: two[0][k] for k in keep} == {k: alone[0][k] for k in keep} and two[1]["seed"] == 1
    # every row carries the floors of its splits; the lookahead floor exists in form V only
    v_row, q_row = a[0], a[2]
    for split in ("train", "test"):
        assert v_row[f"floor_random_{split}"] == pytest.approx(0.0, abs=1e-12)
        assert 0 < v_row[f"floor_goal_blind_{split}"] < 0.5 and 0 < v_row[f"floor_lookahead_zero_{split}"] < 0.5
        assert np.isnan(q_row[f"floor_lookahead_zero_{split}"])


def test_fig7_partially_symmetric_shares_the_features():
    cfg = interpolation.Fig7Config(seeds=1, hidden=16, samples=(100,), forms=("V",), shared_features="onehot")
    (row,) = interpolation.fig7_cell(cfg, "partially_symmetric")
    assert row["state_input"] == row["goal_input"] == "onehot" and row["arch"] == "partially_symmetric"


def test_partially_symmetric_refuses_different_state_and_goal_features(world):
    _, mdp, q, w = world
    x_s, x_g = w.features("onehot"), w.features("coords")
    with pytest.raises(
        ConfigError,
        match=r"fig7_interpolation\.archs: partially_symmetric shares the first layer.*"
        r"121 state and 2 goal features",
    ):
        two_stage_start(
            "partially_symmetric",
            "V",
            x_s,
            x_g,
            q,
            np.arange(30),
            7,
            16,
            0,
            mdp.n_actions,
            arch_param="fig7_interpolation.archs",
        )
    with pytest.raises(
        ConfigError, match=r"fig7_interpolation\.rank: rank 40 exceeds the 68 x 30 data matrix; lower it"
    ):
        two_stage_start(
            "two_stream",
            "V",
            x_s,
            x_g,
            q,
            np.arange(30),
            40,
            16,
            0,
            mdp.n_actions,
            rank_param="fig7_interpolation.rank",
        )


def test_fig8_cell_reproducible_and_tests_on_the_fourth_room():
    layout = load_layout("four_rooms")
    cfg = extrapolation.Fig8Config(steps=30, hidden=16, fine_tune_steps=10)
    rows_a, values_a = extrapolation.fig8_cell(cfg, 4)
    rows_b, values_b = extrapolation.fig8_cell(cfg, 4)
    assert same_rows(rows_a, rows_b)
    for k in values_a:
        np.testing.assert_array_equal(values_a[k], values_b[k])
    assert [(r["form"], r["features"], r["fine_tune"]) for r in rows_a] == [
        ("V", "observation", 0),
        ("V", "observation", 10),
        ("V", "onehot", 0),
        ("V", "onehot", 10),
    ]
    goals = np.unique(values_a["goal"])
    assert len(goals) == 3 and (layout.cells[goals] >= 6).all()  # test goals lie in the bottom-right room
    assert len(values_a["value"]) == 4 * 3 * 68 * 4  # settings x goals x states x actions
    first = slice(0, 3 * 68 * 4)  # the cell's first setting, the one the figure draws
    assert set(values_a["features"][first]) == {"observation"} and set(values_a["fine_tune"][first]) == {0}
    q = value_iteration(grid_mdp(layout, 0.9), goals).ravel()
    np.testing.assert_allclose(values_a["q_star"][first], q)
    np.testing.assert_array_equal(values_a["row"][:4], [layout.cells[0, 0]] * 4)
    assert all(0 <= r["floor_goal_blind_test"] < 1 and r["floor_random_test"] == pytest.approx(0) for r in rows_a)


def test_fig8_q_form_and_a_user_layout(tmp_path, monkeypatch):
    """Fig. 8 on a user's gridworld (layouts/example.txt): two 3 x 3 rooms joined by a door, test goals in the right."""
    (tmp_path / "two.txt").write_text("wwwwwwwww\nw   w   w\nw       w\nw   w   w\nwwwwwwwww\n")
    monkeypatch.chdir(tmp_path)
    cfg = extrapolation.Fig8Config(
        env="file",
        layout_file="two.txt",
        test_room=1,
        forms=("Q",),
        features=("onehot",),
        steps=20,
        hidden=8,
        fine_tune_steps=0,
    )
    (row,), values = extrapolation.fig8_cell(cfg, 0)
    assert row["form"] == "Q" and row["fine_tune"] == 0 and np.isnan(row["floor_lookahead_zero_test"])
    goals = np.unique(values["goal"])
    assert len(goals) == 3 and (values["col"][np.isin(values["goal"], goals)] >= 0).all()
    assert row["policy_quality_test"] <= 1.0 and (np.unique(values["row"]) == [1, 2, 3]).all()


@pytest.mark.parametrize("method", curves.FIG3_METHODS)
def test_fig3_cell_rows_reproducible(method):
    cfg = curves.Fig3Config(seeds=1, steps=40, eval_every=20, hidden=16)
    rows_a, times_a = curves.fig3_cell(cfg, method)
    rows_b, _ = curves.fig3_cell(cfg, method)
    assert same_rows(rows_a, rows_b)
    assert [(r["form"], r["step"]) for r in rows_a] == [("V", 20), ("V", 40), ("Q", 20), ("Q", 40)]
    assert [t["step"] for t in times_a] == [20, 40, 20, 40] and all(t["seconds"] >= 0 for t in times_a)
    assert all("floor_goal_blind_test" in r for r in rows_a)


def test_goal_candidates_leave_out_lava_unless_asked():
    from uvfa.envs.world import make_world

    lava = make_world("one_room_7x7", None, 0.9)
    assert lava.lava.any()
    np.testing.assert_array_equal(lava.goal_candidates(False), np.flatnonzero(~lava.lava))
    np.testing.assert_array_equal(lava.goal_candidates(True), np.arange(lava.n_states))
    train, test = split_candidates(lava.goal_candidates(False), 0.5, 0, "p")
    assert not lava.lava[train].any() and not lava.lava[test].any()
    assert len(train) + len(test) == int((~lava.lava).sum())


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
        ("fig7_interpolation", {"archs": ["concat"]}, "fig7_interpolation.archs"),
        ("fig7_interpolation", {"forms": ["V", "V"]}, "fig7_interpolation.forms"),
        ("fig7_interpolation", {"forms": []}, "fig7_interpolation.forms"),
        ("fig7_interpolation", {"forms": ["W"]}, "fig7_interpolation.forms"),
        ("fig7_interpolation", {"samples": [100, 100]}, "fig7_interpolation.samples"),
        ("fig7_interpolation", {"env": "five_rooms"}, "fig7_interpolation.env"),
        ("fig7_interpolation", {"env": "file", "layout_file": ""}, "fig7_interpolation.layout_file"),
        ("fig7_interpolation", {"lava_goals": "no"}, "fig7_interpolation.lava_goals"),
        ("fig7_interpolation", {"shared_features": "pixels"}, "fig7_interpolation.shared_features"),
        ("fig8_extrapolation", {"arch": "concat"}, "fig8_extrapolation.arch"),
        ("fig8_extrapolation", {"fine_tune_steps": -1}, "fig8_extrapolation.fine_tune_steps"),
        ("fig8_extrapolation", {"env": "five_rooms"}, "fig8_extrapolation.env"),
        ("fig8_extrapolation", {"env": "minigrid_fourrooms"}, "fig8_extrapolation.arch"),  # shares phi's layer
        ("fig8_extrapolation", {"goal_set_features": "observation"}, "fig8_extrapolation.goal_set_features"),
        ("fig8_extrapolation", {"features": ["onehot", "onehot"]}, "fig8_extrapolation.features"),
        ("fig8_extrapolation", {"features": ["pixels"]}, "fig8_extrapolation.features"),
        ("fig8_extrapolation", {"forms": ["Q", "X"]}, "fig8_extrapolation.forms"),
        ("fig8_extrapolation", {"fine_tune_lr": 0}, "fig8_extrapolation.fine_tune_lr"),
        ("fig3_learning_curves", {"methods": ["e2e_dot", "sgd"]}, "fig3_learning_curves.methods"),
        ("fig3_learning_curves", {"bogus": 1}, "fig3_learning_curves.bogus"),
        ("fig3_learning_curves", {"gamma": 1.0}, "fig3_learning_curves.gamma"),
        ("fig3_learning_curves", {"env": "lava_file", "layout_file": ""}, "fig3_learning_curves.layout_file"),
    ],
)
def test_bad_experiment_params_name_the_param(section, values, param):
    with pytest.raises(ConfigError, match=param.replace(".", r"\.")):
        from_mapping(SECTIONS[section], section, values)


def test_a_missing_layout_file_names_the_param(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = curves.Fig3Config(env="file", layout_file="../layouts/nowhere.txt", seeds=1, steps=2, eval_every=1)
    with pytest.raises(ConfigError, match=r"fig3_learning_curves\.layout_file: .*nowhere\.txt"):
        curves.fig3_cell(cfg, "e2e_dot")


def test_room_split_refuses_an_unknown_room():
    with pytest.raises(ConfigError, match=r"fig8_extrapolation\.test_room"):
        extrapolation.fig8_cell(extrapolation.Fig8Config(test_room=7, steps=5, hidden=8), 0)


def test_fig8_holds_out_a_lavaworld_room_without_its_lava():
    """A LavaWorld's rooms are its own (World.goal_rooms); lava cells are no goals unless lava_goals."""
    cfg = extrapolation.Fig8Config(
        env="two_rooms_7x7", test_room=1, steps=10, hidden=8, fine_tune_steps=0, features=("observation",), rank=3
    )
    (row,) = extrapolation.fig8_cell(cfg, 0)[0]
    world = experiment_world("fig8_extrapolation", "two_rooms_7x7", "", 0.9)
    free = ~world.lava
    assert row["env"] == "two_rooms_7x7" and row["lava_goals"] is False
    assert np.isfinite(row["policy_quality_test"]) and np.isfinite(row["policy_quality_train"])
    _, values = extrapolation.fig8_cell(dataclasses.replace(cfg, figure_goals=50), 0)
    assert set(values["goal"]) == set(np.flatnonzero(free & (world.cells[:, 0] == 1)))


def test_rows_carry_the_params_that_made_them():
    cfg = interpolation.Fig7Config(seeds=1, hidden=16, lr=0.01, samples=(100,), forms=("Q",))
    (row,) = interpolation.fig7_cell(cfg, "two_stream")
    assert row["lr"] == 0.01 and row["hidden"] == 16 and row["goal_features"] == "coords" and row["samples"] == 100
    assert row["env"] == "four_rooms" and row["lava_goals"] is False and "forms" not in row and "archs" not in row


def test_fig8_report_draws_and_summarises_the_cells(tmp_path):
    import pandas as pd

    cells = tmp_path / "cells"
    cells.mkdir()
    frames = []
    for seed in (0, 1):
        rows, values = extrapolation.fig8_cell(
            extrapolation.Fig8Config(steps=10, hidden=8, fine_tune_steps=5, features=("onehot",)), seed
        )
        pd.DataFrame(values).to_csv(cells / f"seed_{seed}_values.csv", index=False)
        frames.append(pd.DataFrame(rows))
    results = pd.concat(frames, ignore_index=True)
    extrapolation.FIG8.report(tmp_path, results, lambda suffix: [])  # it reads the first seed's values itself
    import json

    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["form"], summary["features"], summary["fine_tune"], summary["seeds"]) == ("V", "onehot", 0, 2)
    assert [(s["fine_tune"]) for s in summary["settings"]] == [0, 5]
    head = results[results["fine_tune"] == 0]["policy_quality_test"]
    assert summary["policy_quality_test_mean"] == pytest.approx(head.mean())
    assert (tmp_path / "fig8_extrapolation.png").stat().st_size > 0
    assert (tmp_path / "fig8_policy_quality.png").stat().st_size > 0


def test_fig7_and_fig3_figures_draw(tmp_path):
    import pandas as pd

    from uvfa.plots import four_rooms as plots

    rows = interpolation.fig7_cell(interpolation.Fig7Config(seeds=1, hidden=8, samples=(100, 200)), "two_stream")
    plots.interpolation(tmp_path / "fig7.png", pd.DataFrame(rows))
    rows, timings = curves.fig3_cell(curves.Fig3Config(seeds=1, steps=20, eval_every=10, hidden=8), "two_stage_dot")
    plots.learning_curves(tmp_path / "fig3.png", pd.DataFrame(rows), pd.DataFrame(timings))
    assert (tmp_path / "fig7.png").stat().st_size > 0 and (tmp_path / "fig3.png").stat().st_size > 0


def test_report_collects_only_the_listed_cells(tmp_path, monkeypatch):
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "stages"))

    from uvfa.core.errors import InputError
    from uvfa.pipeline.params import load_params

    import _experiments

    cells = tmp_path / "cells"
    cells.mkdir()
    for r in (1, 2, 3):
        (cells / f"rank_{r}.csv").write_text("rank\n%d\n" % r)
    path = tmp_path / "params.yaml"
    path.write_text("fig5_rank:\n  ranks: [1, 3]\n")
    params = load_params(path, _experiments.SECTIONS)
    values = _experiments.sweep_values(params, "fig5_rank")
    assert params.read == {"fig5_rank.ranks"}  # the report depends on the list alone
    paths = _experiments.sweep_paths(values, "fig5_rank", "rank_{}.csv", cells)
    assert [p.name for p in paths] == ["rank_1.csv", "rank_3.csv"]
    (cells / "e2e_dot.csv").write_text("x\n")
    with pytest.raises(InputError, match=r"e2e_dot_timings\.csv: missing cell"):
        _experiments.sweep_paths(["e2e_dot"], "fig3_learning_curves", "{}.csv", cells, suffix="_timings")
    path.write_text("fig5_rank:\n  ranks: []\n")
    with pytest.raises(ConfigError, match=r"fig5_rank\.ranks: must be a non-empty list"):
        _experiments.sweep_values(load_params(path, _experiments.SECTIONS), "fig5_rank")
