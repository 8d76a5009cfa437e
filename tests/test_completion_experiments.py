"""Tabular completion experiments (section 4.1; Figs. 5, 6 and 13): hand-computed tiny cases, reproducible rows,
each method's own budget, and bad params named."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from conftest import CORRIDOR_TEXT

from uvfa.core.config import from_mapping
from uvfa.core.errors import ConfigError
from uvfa.core.matrix import data_matrix
from uvfa.core.truth import value_iteration
from uvfa.envs.world import make_world
from uvfa.experiments import completion as C
from uvfa.experiments.registry import SECTIONS

#: by hand, gamma 0.9: entering the goal pays 1, so V*_g(s) = 0.9 ** (d(s, g) - 1), and V*_g(g) = 1 (a move into
#: the wall re-enters g); as M[s, g] (symmetric here)
V_CORRIDOR = np.array([[1.0, 1.0, 0.9], [1.0, 1.0, 1.0], [0.9, 1.0, 1.0]])


def same(a: list[dict], b: list[dict]) -> None:
    """Equal rows, NaN equal to NaN (a form-Q row's lookahead floor is NaN, and NaN != NaN in a dict compare)."""
    pd.testing.assert_frame_equal(pd.DataFrame(a), pd.DataFrame(b), check_exact=True)


@pytest.fixture(scope="module")
def corridor_truth(tmp_path_factory):
    path = tmp_path_factory.mktemp("layouts") / "corridor.txt"
    path.write_text(CORRIDOR_TEXT)
    world = make_world("file", str(path), 0.9)
    return world, value_iteration(world.mdp, np.arange(world.n_states))


def test_the_matrices_of_both_forms_by_hand(corridor_truth):
    world, q = corridor_truth
    np.testing.assert_allclose(data_matrix(q, np.arange(3), "V"), V_CORRIDOR, atol=1e-12)
    m = data_matrix(q, np.array([0, 2]), "Q")  # rows s * A + a (up, right, down, left), goal columns 0, 2
    assert m.shape == (12, 2)
    # goal 0 from state 1: up / down bump the wall (0.9 V(1) = 0.9), right goes away (0.9 * 0.9), left enters g (1)
    np.testing.assert_allclose(m[4:8, 0], [0.9, 0.81, 0.9, 1.0], atol=1e-12)
    np.testing.assert_allclose(m.reshape(3, 4, 2).max(axis=1), V_CORRIDOR[:, [0, 2]], atol=1e-12)
    with pytest.raises(ValueError, match="form"):
        data_matrix(q, np.arange(3), "W")


def test_rank_one_completion_fills_the_hidden_entry_by_hand():
    """M = u v^T with u = (1, 2, 3), v = (1, 2); hiding M[2, 1] = 6, a rank-1 fit of the rest must give
    M[2, 0] M[0, 1] / M[0, 0] = 3 * 2 / 1 = 6."""
    m = np.array([[1.0, 2.0], [2.0, 4.0], [3.0, 6.0]])
    mask = np.ones_like(m, dtype=bool)
    mask[2, 1] = False
    for method, options in (("als", {"ridge": 1e-9, "iterations": 500}), ("optspace", {"iterations": 500})):
        recon = C.complete_factors(method, m, mask, 1, 0, **options).reconstruct()
        assert recon[2, 1] == pytest.approx(6.0, abs=1e-4), method


def test_full_rank_v_completion_acts_optimally_and_the_bound_is_exact(corridor_truth):
    world, q = corridor_truth
    rows = C.completion_rows("fig6_sparsity", q, world.mdp, 3, 0.0, 1, "als", form="V")
    als, bound = rows
    assert bound["method"] == "svd_full" and bound["mse_all"] < 1e-20 and np.isnan(bound["mse_hidden"])
    assert bound["policy_quality"] == pytest.approx(1.0, abs=1e-9)  # the lookahead of V* is Q*
    assert bound["mse_q_all"] < 1e-20
    assert als["policy_quality"] > 0.99 and als["mse_all"] < 1e-3  # ridge 0.05 shrinks, just a little
    # three states, rank 3: 3 * (3 + 3 - 3) degrees of freedom, 9 entries observed
    assert als["degrees_of_freedom"] == 9 and als["observed_entries"] == 9 and als["n_goals"] == 3
    assert als["floor_random_all"] == pytest.approx(0.0, abs=1e-12)
    assert 0 < als["floor_lookahead_zero_all"] < 1 and np.isfinite(als["floor_goal_blind_all"])
    q_rows = C.completion_rows("fig6_sparsity", q, world.mdp, 3, 0.0, 1, "svd_zero_fill", form="Q")
    assert q_rows[1]["policy_quality"] == pytest.approx(1.0, abs=1e-9) and np.isnan(
        q_rows[0]["floor_lookahead_zero_all"]
    )


def test_cells_run_every_env_and_form_and_rows_are_reproducible_per_seed():
    cfg = C.Fig5Config(seeds=2)
    a, b = C.fig5_cell(cfg, 3), C.fig5_cell(cfg, 3)
    same(a, b)
    keys = [(r["env"], r["form"], r["seed"], r["method"]) for r in a]
    assert keys == [
        (env, form, seed, method)
        for env in ("four_rooms", "one_room_7x7")
        for form in ("V", "Q")
        for seed in (0, 1)
        for method in ("als", "svd_full")
    ]
    # a seed's rows do not depend on how many seeds run
    one = C.fig5_cell(C.Fig5Config(seeds=1, envs=("one_room_7x7",), forms=("Q",)), 3)
    mine = [{**r, "seeds": 1} for r in a if r["env"] == "one_room_7x7" and r["form"] == "Q" and r["seed"] == 0]
    same(one, mine)
    row = a[0]
    assert row["rank"] == 3 and row["sparsity"] == 0.5 and row["method"] == "als" and row["iterations"] == 50
    assert (
        row["ridge"] == 0.05
        and row["steps"] == 2000
        and row["lava_goals"] is False
        and row["layout_file"] == "../layouts/example.txt"
    )
    assert "envs" not in row and "forms" not in row and "ranks" not in row
    for r in a:
        assert {"floor_random_all", "floor_goal_blind_all", "floor_lookahead_zero_all"} <= set(r)
        assert np.isnan(r["floor_lookahead_zero_all"]) == (r["form"] == "Q")
    six = C.fig6_cell(C.Fig6Config(seeds=1, envs=("four_rooms",)), 0.3)
    assert [(r["form"], r["rank"], r["sparsity"]) for r in six] == [("V", 7, 0.3)] * 2 + [("Q", 7, 0.3)] * 2


def test_lava_cells_are_goals_only_with_lava_goals():
    world = make_world("one_room_7x7", None, 0.9)
    n_lava = int(world.lava.sum())
    assert n_lava > 0
    rows = C.fig5_cell(C.Fig5Config(seeds=1, envs=("one_room_7x7",)), 2)
    assert {r["n_goals"] for r in rows} == {world.n_states - n_lava}
    # the matrix keeps every state as a row: V form S x G, Q form (S A) x G entries, half observed
    v_row = next(r for r in rows if r["form"] == "V")
    assert v_row["observed_entries"] == round(0.5 * world.n_states * (world.n_states - n_lava))
    with_lava = C.fig5_cell(C.Fig5Config(seeds=1, envs=("one_room_7x7",), lava_goals=True), 2)
    assert {r["n_goals"] for r in with_lava} == {world.n_states}
    assert C.fig5_cell(C.Fig5Config(seeds=1, envs=("four_rooms",), forms=("V",)), 2)[0]["n_goals"] == 68


def test_a_users_layout_file_is_a_world(corridor):
    rows = C.fig5_cell(C.Fig5Config(seeds=1, envs=("file",), layout_file=corridor, sparsity=0.3), 2)
    assert {r["env"] for r in rows} == {"file"} and {r["n_goals"] for r in rows} == {3}
    assert rows[0]["layout_file"] == corridor


def test_masked_sgd_gets_its_own_step_budget_not_iterations(monkeypatch):
    """The old cells handed ``iterations`` (50, OptSpace's budget) to masked_sgd as its number of Adam steps."""
    from uvfa.core import completion as core

    seen = []
    real = core.masked_sgd

    def spy(*args, **kwargs):
        seen.append(kwargs["steps"])
        return real(*args, **kwargs)

    monkeypatch.setattr(core, "masked_sgd", spy)
    cfg = C.Fig5Config(seeds=1, envs=("one_room_7x7",), forms=("V",), method="masked_sgd", iterations=3, steps=11)
    (row, _) = C.fig5_cell(cfg, 2)
    assert seen == [11] and row["steps"] == 11 and row["iterations"] == 3
    direct = C.complete_factors("masked_sgd", np.eye(3) + 1, np.ones((3, 3), bool), 1, 0, iterations=3, steps=11)
    assert seen == [11, 11] and direct.phi_hat.shape == (3, 1)


def test_every_method_runs_and_is_reproducible():
    for method in C.COMPLETION_METHODS:
        cfg = C.Fig6Config(seeds=1, envs=("one_room_7x7",), forms=("V",), method=method, iterations=5, steps=20)
        a, b = C.fig6_cell(cfg, 0.5), C.fig6_cell(cfg, 0.5)
        same(a, b)
        assert a[0]["method"] == method and np.isfinite(a[0]["policy_quality"]), method


def test_the_mask_is_redrawn_until_every_row_and_column_is_observed():
    from uvfa.core.matrix import observation_mask

    plain = observation_mask((6, 5), 0.5, np.random.default_rng(2))
    np.testing.assert_array_equal(C.draw_mask((6, 5), 0.5, 2, "x.sparsity"), plain)  # a valid first draw is kept
    redrawn = C.draw_mask((6, 5), 0.5, 3, "x.sparsity")  # seed 3's first draw empties column 3: drawn again
    assert redrawn.any(axis=0).all() and redrawn.any(axis=1).all() and (~redrawn).sum() == 15
    # 20 x 4 at half hidden: seed 0's plain draw empties row 2; the redraw does not, and is itself reproducible
    with pytest.raises(ConfigError):
        observation_mask((20, 4), 0.5, np.random.default_rng(0))
    mask = C.draw_mask((20, 4), 0.5, 0, "x.sparsity")
    assert mask.any(axis=1).all() and mask.any(axis=0).all() and (~mask).sum() == 40
    np.testing.assert_array_equal(mask, C.draw_mask((20, 4), 0.5, 0, "x.sparsity"))
    with pytest.raises(ConfigError, match=r"x\.sparsity: .*\(in 100 draws\)"):
        C.draw_mask((200, 1), 0.5, 0, "x.sparsity")


def test_defaults_are_the_papers_settings():
    five, six, thirteen = C.Fig5Config(), C.Fig6Config(), C.Fig13Config()
    assert five.ranks == tuple(range(1, 21)) and five.sparsity == 0.5 and five.seeds == 10
    assert six.rank == 7 and six.sparsities[0] == 0.0 and six.sparsities[-1] == 0.8
    assert five.method == six.method == thirteen.method == "als"
    assert five.forms == ("V", "Q") and five.envs == ("four_rooms", "one_room_7x7") and five.lava_goals is False
    assert thirteen.form == "V" and thirteen.lava_goals is False


@pytest.mark.parametrize(
    "section, values, param",
    [
        ("fig5_rank", {"envs": ["four_rooms", "five_rooms"]}, "fig5_rank.envs"),
        ("fig5_rank", {"envs": ["four_rooms", "four_rooms"]}, "fig5_rank.envs"),
        ("fig5_rank", {"forms": ["V", "W"]}, "fig5_rank.forms"),
        ("fig6_sparsity", {"forms": ["Q", "Q"]}, "fig6_sparsity.forms"),
        ("fig5_rank", {"lava_goals": "no"}, "fig5_rank.lava_goals"),
        ("fig5_rank", {"method": "nmf"}, "fig5_rank.method"),
        ("fig5_rank", {"steps": 0}, "fig5_rank.steps"),
        ("fig5_rank", {"ridge": 0.0}, "fig5_rank.ridge"),
        ("fig5_rank", {"gamma": 1.0}, "fig5_rank.gamma"),
        ("fig5_rank", {"envs": ["file"], "layout_file": ""}, "fig5_rank.layout_file"),
        ("fig5_rank", {"envs": ["file", "lava_file"], "layout_file": "x.txt"}, "fig5_rank.envs"),
        ("fig6_sparsity", {"rank": 0}, "fig6_sparsity.rank"),
        ("fig6_sparsity", {"sparsities": [0.5, 1.0]}, "fig6_sparsity.sparsities"),
        ("fig13_completion", {"env": "gym"}, "fig13_completion.env"),
        ("fig13_completion", {"form": "W"}, "fig13_completion.form"),
        ("fig13_completion", {"env": "lava_file", "layout_file": ""}, "fig13_completion.layout_file"),
        ("fig13_completion", {"lava_goals": 1}, "fig13_completion.lava_goals"),
    ],
)
def test_bad_params_name_the_param(section, values, param):
    sections = {name: SECTIONS[name] for name in ("fig5_rank", "fig6_sparsity", "fig13_completion")}
    with pytest.raises(ConfigError, match=param.replace(".", r"\.")):
        from_mapping(sections[section], section, values)


def test_a_layout_file_beside_a_built_in_world_is_accepted():
    """layout_file always names a file (the cell stage depends on it: experiments/dvc.yaml interpolates it); a
    built-in world does not read it."""
    cfg = from_mapping(C.Fig5Config, "fig5_rank", {"envs": ["four_rooms"], "layout_file": "../layouts/other.txt"})
    assert cfg.layout_file == "../layouts/other.txt" and C.Fig5Config().layout_file == "../layouts/example.txt"


def test_bad_inputs_at_run_time_name_the_param(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match=r"fig5_rank\.ranks: rank 40 exceeds the 36 x 27 data matrix; lower it"):
        C.fig5_cell(C.Fig5Config(seeds=1, envs=("one_room_7x7",)), 40)
    with pytest.raises(ConfigError, match=r"fig6_sparsity\.rank: rank 30 exceeds"):
        C.fig6_cell(C.Fig6Config(seeds=1, envs=("one_room_7x7",), rank=30), 0.5)
    with pytest.raises(ConfigError, match=r"fig5_rank\.layout_file: .*no such layout file"):
        C.fig5_cell(C.Fig5Config(seeds=1, envs=("file",), layout_file="../layouts/missing.txt"), 2)
    (tmp_path / "bad.txt").write_text("wwww\nwxxw\nwwww\n")
    with pytest.raises(ConfigError, match=r"bad\.txt: line 2, column 2: unknown character"):
        C.fig5_cell(C.Fig5Config(seeds=1, envs=("file",), layout_file="bad.txt"), 1)
    with pytest.raises(ConfigError, match=r"fig13_completion\.rank: rank 60 exceeds"):
        C.fig13_completion(C.Fig13Config(rank=60))
    with pytest.raises(ConfigError, match=r"fig5_rank\.forms"):
        C.completion_rows("fig5_rank", np.zeros((2, 2, 4)), None, 1, 0.0, 1, "als", form="W")


@pytest.mark.parametrize("form", ["V", "Q"])
def test_fig13_reconstruction_is_the_factor_product(form):
    cfg = C.Fig13Config(form=form, iterations=5)
    res = C.fig13_completion(cfg)
    world = make_world("two_rooms_7x7", None, 0.9)
    goals = np.flatnonzero(~world.lava)  # lava_goals false: the lava cells are no columns
    rows = world.n_states * (4 if form == "Q" else 1)
    np.testing.assert_allclose(res["reconstruction"], res["phi_hat"] @ res["psi_hat"].T)
    assert res["matrix"].shape == res["mask"].shape == res["reconstruction"].shape == (rows, goals.size)
    assert res["phi_hat"].shape == (rows, 7) and res["psi_hat"].shape == (goals.size, 7)
    np.testing.assert_array_equal(res["goals"], goals)
    assert 0.45 < 1 - res["mask"].mean() < 0.55 and np.isfinite(res["mse_hidden"])
    assert res["floors"]["floor_random_all"] == pytest.approx(0.0, abs=1e-12)
    assert np.isnan(res["floors"]["floor_lookahead_zero_all"]) == (form == "Q")
    again = C.fig13_completion(cfg)
    np.testing.assert_array_equal(res["reconstruction"], again["reconstruction"])
    assert res["policy_quality"] == again["policy_quality"]


def test_the_figures_draw_every_env_and_form(tmp_path):
    from uvfa.plots import four_rooms as P

    cfg = C.Fig5Config(seeds=2, envs=("one_room_7x7",))
    rows = C.fig5_cell(cfg, 2) + C.fig5_cell(cfg, 12)  # rank 12 is past the V matrix's identifiable rank 9
    P.completion_sweep(tmp_path / "fig5.png", pd.DataFrame(rows), "rank")
    first = (tmp_path / "fig5.png").read_bytes()
    P.completion_sweep(tmp_path / "fig5.png", pd.DataFrame(rows), "rank")
    assert first[:8] == b"\x89PNG\r\n\x1a\n" and (tmp_path / "fig5.png").read_bytes() == first
    old = pd.DataFrame(rows).drop(columns=["env", "form"])  # rows of before the envs and forms still draw
    P.completion_sweep(tmp_path / "old.png", old[old["seed"] == 0], "rank")
    assert (tmp_path / "old.png").is_file()
