"""LavaWorld experiments (Figs. 2, 3, 7, 9, 12, 13): param validation, reproducible rows, the Horde pipeline,
observation-only inputs, and the figures. Tiny configs throughout."""

from __future__ import annotations

import numpy as np
import pytest

from uvfa.core.config import from_mapping
from uvfa.core.errors import ConfigError
from uvfa.core.goals import disjoint_goals, split_candidates
from uvfa.core.matrix import data_matrix
from uvfa.core.metrics import split_scores, values_of_form
from uvfa.envs.world import World, make_world, world_from_text
from uvfa.experiments import completion as C
from uvfa.experiments import curves, interpolation
from uvfa.experiments import factors as F
from uvfa.experiments import horde as H
from uvfa.experiments.common import experiment_world
from uvfa.experiments.registry import SECTIONS
from uvfa.plots import lavaworld as P

TINY3 = dict(seeds=1, steps=20, eval_every=10, hidden=8)
TINY9 = dict(b1=(300,), seeds=1, b2=20000, b3_min=10, b3_max=40, b3_points=3, hidden=8)


@pytest.mark.parametrize(
    "section, values, param",
    [
        ("fig2_embeddings", {"env": "lava_file"}, "fig2_embeddings.env"),  # a name alone: no layout file
        ("fig2_embeddings", {"perplexity": 0.0}, "fig2_embeddings.perplexity"),
        ("fig2_embeddings", {"tsne_iterations": 10}, "fig2_embeddings.tsne_iterations"),
        ("lava_fig3_learning_curves", {"methods": ["e2e_dot", "sgd"]}, "lava_fig3_learning_curves.methods"),
        ("lava_fig3_learning_curves", {"gamma": 1.0}, "lava_fig3_learning_curves.gamma"),
        ("lava_fig3_learning_curves", {"eval_every": 0}, "lava_fig3_learning_curves.eval_every"),
        ("lava_fig3_learning_curves", {"bogus": 1}, "lava_fig3_learning_curves.bogus"),
        ("lava_fig7_interpolation", {"samples": [100, 0]}, "lava_fig7_interpolation.samples"),
        ("lava_fig7_interpolation", {"train_goal_fraction": 1.0}, "lava_fig7_interpolation.train_goal_fraction"),
        ("lava_fig7_interpolation", {"rank": 0}, "lava_fig7_interpolation.rank"),
        ("fig9_horde", {"b1": [1000, -5]}, "fig9_horde.b1"),
        ("fig9_horde", {"rank": 13}, "fig9_horde.rank"),
        ("fig9_horde", {"horde_lr": 1.5}, "fig9_horde.horde_lr"),
        ("fig9_horde", {"test_goals": 200}, "fig9_horde.test_goals"),
        ("fig9_horde", {"b3_min": 100, "b3_max": 50}, "fig9_horde.b3_max"),
        ("fig9_horde", {"b3_min": 100, "b3_max": 250}, "fig9_horde.b3_max"),
        ("fig9_horde", {"balance": 1}, "fig9_horde.balance"),
        ("fig12_transfer", {"seeds": [0, -1]}, "fig12_transfer.seeds"),
        ("fig12_transfer", {"form": "W"}, "fig12_transfer.form"),
        ("fig12_transfer", {"arch": "concat"}, "fig12_transfer.arch"),
        ("fig12_transfer", {"pretrain_steps": 0}, "fig12_transfer.pretrain_steps"),
        ("fig12_transfer", {"env": "file", "layout_file": ""}, "fig12_transfer.layout_file"),
        ("fig13_completion", {"sparsity": 1.0}, "fig13_completion.sparsity"),
        ("fig13_completion", {"method": "nmf"}, "fig13_completion.method"),
        ("fig13_completion", {"seed": -1}, "fig13_completion.seed"),
    ],
)
def test_bad_params_name_the_param(section, values, param):
    with pytest.raises(ConfigError, match=param.replace(".", r"\.")):
        from_mapping(SECTIONS[section], section, values)


def test_default_configs_validate():
    for cls in (F.Fig2Config, H.Fig9Config, C.Fig13Config, curves.LavaFig3Config, interpolation.LavaFig7Config):
        cls().validate()
    assert H.Fig9Config().checkpoints().tolist() == [100, 300, 1000, 3200, 10000]
    assert H.Fig9Config(b3_max=30000, b3_points=7).checkpoints()[-1] == 30000


def test_rooms_that_look_alike_get_equal_inputs():
    room = "E..\n.L.\n..D\n"
    world = world_from_text("lavaworld", room + "\n" + room, 0.9)
    x = world.features("observation")  # what every cell function feeds phi and psi
    half = world.n_states // 2
    assert x.shape == (world.n_states, 3 * 3 * 4)
    np.testing.assert_array_equal(x[:half], x[half:])  # room 1 state k == room 0 state k, pixel for pixel
    assert len(np.unique(x[:half], axis=0)) == half  # within a room, every state is told apart
    assert (world.cells[:half, 0] == 0).all() and (world.cells[half:, 0] == 1).all()  # distinct true states


def test_pixel_inputs_of_a_tiny_room_by_hand():
    world = world_from_text("lavaworld", "E..\n.L.\n..D\n", 0.9)
    x = world.features("observation")
    a, lv, e, d = np.eye(4, dtype=np.float32)  # channels agent, lava, empty, door
    agent_top_left = np.stack([a, e, e, e, lv, e, e, e, d])  # state 0: the agent on the entry cell
    agent_bottom = np.stack([e, e, e, e, lv, e, e, a, d])  # state 7: the agent left of the door
    assert x.dtype == np.float32 and x.shape == (8, 36)
    np.testing.assert_array_equal(x[0], agent_top_left.ravel())
    np.testing.assert_array_equal(x[7], agent_bottom.ravel())
    np.testing.assert_array_equal(world.lava, [False] * 4 + [True] + [False] * 3)


@pytest.mark.parametrize("name", ["one_room_7x7", "two_rooms_7x7", "three_rooms_7x7"])
def test_experiment_worlds_are_worlds_with_pixel_inputs(name):
    world = make_world(name, None, 0.9)
    assert isinstance(world, World) and world.kind == "lavaworld"
    x = world.features("observation")
    assert x.shape == (world.n_states, 7 * 7 * 4) and x.dtype == np.float32
    # by hand from the layout text: each state's room, drawn with the agent on its cell
    rooms = [r.splitlines() for r in world.text.strip("\n").split("\n\n")]
    channel = {".": 2, "E": 2, "L": 1, "D": 3}
    for s in (0, world.n_states // 2, world.n_states - 1):
        room, row, col = world.cells[s]
        want = np.zeros((7, 7, 4), dtype=np.float32)
        for i, line in enumerate(rooms[room]):
            for j, ch in enumerate(line):
                if (i, j) == (row, col):
                    want[i, j, 0] = 1.0
                elif ch in channel:
                    want[i, j, channel[ch]] = 1.0
        np.testing.assert_array_equal(x[s], want.ravel())
    assert (x.reshape(-1, 49, 4)[:, :, 0].sum(axis=1) == 1).all()  # one agent pixel per observation
    assert world.q_star.shape == (world.n_states, world.n_states, world.n_actions)


@pytest.mark.parametrize("method", curves.FIG3_METHODS)
def test_fig3_cell_reproducible(method):
    cfg = curves.LavaFig3Config(**TINY3, forms=("Q",))
    rows_a, times_a = curves.fig3_cell(cfg, method)
    rows_b, _ = curves.fig3_cell(cfg, method)
    assert same_rows(rows_a, rows_b)
    assert [r["step"] for r in rows_a] == [10, 20] and rows_a[0]["env"] == "two_rooms_7x7"
    assert all(np.isfinite(r["mse_test"]) for r in rows_a)
    assert [t["step"] for t in times_a] == [10, 20] and all(t["seconds"] >= 0 for t in times_a)
    assert "seconds" not in rows_a[0]


def test_fig7_cell_reproducible():
    cfg = interpolation.LavaFig7Config(seeds=2, hidden=8, archs=("two_stream",), forms=("Q",))
    a, b = interpolation.lava_fig7_cell(cfg, 100), interpolation.lava_fig7_cell(cfg, 100)
    assert same_rows(a, b) and [r["seed"] for r in a] == [0, 1] and a[0]["steps"] == 5 and a[0]["samples"] == 100


def test_fig9_cell_reproducible_rows_per_checkpoint():
    cfg = H.Fig9Config(**TINY9)
    a, b = H.fig9_cell(cfg, 300), H.fig9_cell(cfg, 300)
    assert a == b
    assert [r["b3"] for r in a] == [10, 20, 40] and {r["b1"] for r in a} == {300}
    assert all(np.isfinite(r[k]) for r in a for k in ("mse_train", "mse_test", "policy_quality_train", "phi_loss"))


def test_fig9_nmse_is_mse_over_the_variance_of_q_star():
    cfg = H.Fig9Config(**TINY9)
    rows = H.fig9_cell(cfg, 300)
    world = make_world(cfg.env, None, cfg.gamma)
    q_star, free = world.q_star, ~world.lava
    train, test = disjoint_goals(
        np.flatnonzero(~world.lava), cfg.n_demons, cfg.test_goals, np.random.default_rng([0, 0]), "p"
    )
    for split, goals in (("train", train), ("test", test)):
        var = float(q_star[goals][:, free].var())  # over the same (g, non-lava s, a) entries as the MSE
        assert 0.0 < var < 1.0
        for r in rows:
            assert r[f"nmse_{split}"] == pytest.approx(r[f"mse_{split}"] / var, rel=1e-12)


def test_fig9_goals_disjoint_non_lava_and_fixed_per_seed():
    world = make_world("three_rooms_7x7", None, 0.9)
    train, test = disjoint_goals(np.flatnonzero(~world.lava), 12, 25, np.random.default_rng([3, 0]), "p")
    assert len(train) == 12 and len(test) == 25 and not set(train) & set(test)
    assert not world.lava[train].any() and not world.lava[test].any()
    again = disjoint_goals(np.flatnonzero(~world.lava), 12, 25, np.random.default_rng([3, 0]), "p")
    np.testing.assert_array_equal(train, again[0])


def test_fig9_horde_pipeline_improves_with_experience():
    """Lines 2-17 on a tiny case: demons and their rank-n matrix get closer to Q* as b1 grows."""
    from uvfa.core.factorise import svd_factorise

    world = make_world("one_room_7x7", None, 0.9)
    q_star = world.q_star
    train, _ = disjoint_goals(np.flatnonzero(~world.lava), 4, 4, np.random.default_rng([0, 0]), "p")
    free = ~world.lava
    errors = []
    for b1 in (30, 3000):
        horde = H.horde_stage(world, train, b1, 40000, 1.0, 50, 0)
        assert horde.matrix.shape == (b1, 4)
        np.testing.assert_array_equal(horde.matrix, horde.q[:, horde.history.state, horde.history.action].T)
        demon = ((horde.q[:, free] - q_star[train][:, free]) ** 2).mean()
        h = horde.history
        recon = svd_factorise(horde.matrix, 3).reconstruct()
        factor = ((recon - q_star[train][:, h.state, h.action].T) ** 2).mean()
        errors.append((demon, factor))
    (demon_small, factor_small), (demon_big, factor_big) = errors
    assert demon_big < 0.5 * demon_small and factor_big < factor_small
    assert demon_big < 1e-6  # a deterministic world, lr 1, full coverage: the demons are exact


def test_fig2_embeddings_deterministic_and_consistent():
    cfg = F.Fig2Config(tsne_iterations=250)
    a, b = F.fig2_embeddings(cfg), F.fig2_embeddings(cfg)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    s = len(a["cells"])
    assert a["state_xy"].shape == a["goal_xy"].shape == (s, 2) and a["colours"].shape == (s, 4)
    np.testing.assert_allclose(a["phi_hat"] @ a["psi_hat"].T, a["v_star"], atol=0.2)
    assert (a["colours"][a["lava"], :3] == 0).all()


def _is_png(path) -> bool:
    data = path.read_bytes()
    return data[:8] == b"\x89PNG\r\n\x1a\n" and b"Software" not in data and b"matplotlib" not in data.lower()


@pytest.mark.slow  # trains to convergence or starts a process: the full tier only
def test_plots_write_pngs(tmp_path):
    rng = np.random.default_rng(0)
    fig2 = F.fig2_embeddings(F.Fig2Config(tsne_iterations=250))
    P.fig2(tmp_path / "fig2.png", fig2)
    rows3, times3 = [], []
    for method in ("e2e_dot", "two_stage_dot"):
        for seed in range(2):
            for step in (10, 20):
                rows3.append(
                    {
                        "env": "two_rooms_7x7",
                        "method": method,
                        "seed": seed,
                        "step": step,
                        "mse_test": rng.uniform(0.01, 0.1),
                        "policy_quality_test": rng.uniform(),
                    }
                )
                times3.append({"method": method, "seed": seed, "step": step, "seconds": step * 0.01})
    P.fig3(tmp_path / "fig3.png", rows3, times3)
    rows7 = [
        {
            "samples": n,
            "seed": s,
            "mse_train": rng.uniform(0.01, 0.1),
            "mse_test": rng.uniform(0.01, 0.1),
            "policy_quality_train": rng.uniform(),
            "policy_quality_test": rng.uniform(),
        }
        for n in (100, 1000)
        for s in range(2)
    ]
    P.fig7(tmp_path / "fig7.png", rows7)
    rows9 = [
        {
            "b1": b1,
            "b3": b3,
            "seed": s,
            **{f"{m}_{split}": rng.uniform(0.01, 0.1) for m in ("mse", "nmse") for split in ("train", "test")},
        }
        for b1 in (1000, 10000)
        for b3 in (100, 1000, 10000)
        for s in range(2)
    ]
    P.fig9(tmp_path / "fig9.png", rows9)
    P.fig13(tmp_path / "fig13.png", C.fig13_completion(C.Fig13Config(method="svd_zero_fill")))
    for name in ("fig2", "fig3", "fig7", "fig9", "fig13"):
        assert _is_png(tmp_path / f"{name}.png"), name
    first = (tmp_path / "fig9.png").read_bytes()
    P.fig9(tmp_path / "fig9.png", rows9)
    assert (tmp_path / "fig9.png").read_bytes() == first  # no timestamp: same input, same bytes


# --- Figs. 3 and 7 (LavaWorld): forms, architectures, floors, lava goals, user layouts ---------------------

TINY_LAVA = "E.L\n...\n..D\n"  # 3x3: the door is no state; states 0 1 2(lava) 3 4 5 6 7, row-major


def same_rows(a: list[dict], b: list[dict]) -> bool:
    """Equal rows, NaN equal to NaN (the Q form's lookahead floor is NaN)."""
    same = lambda x, y: x == y or (isinstance(x, float) and isinstance(y, float) and np.isnan(x) and np.isnan(y))  # noqa: E731
    return len(a) == len(b) and all(r.keys() == s.keys() and all(same(r[k], s[k]) for k in r) for r, s in zip(a, b))


def _tiny_layout(tmp_path) -> str:
    path = tmp_path / "tiny_lava.txt"
    path.write_text(TINY_LAVA)
    return str(path)


@pytest.mark.parametrize(
    "section, values, param",
    [
        ("lava_fig7_interpolation", {"archs": ["concat"]}, "lava_fig7_interpolation.archs"),
        ("lava_fig7_interpolation", {"forms": ["V", "W"]}, "lava_fig7_interpolation.forms"),
        ("lava_fig7_interpolation", {"features": "pixels"}, "lava_fig7_interpolation.features"),
        ("lava_fig7_interpolation", {"lava_goals": 1}, "lava_fig7_interpolation.lava_goals"),
        ("lava_fig7_interpolation", {"fine_tune_steps": -1}, "lava_fig7_interpolation.fine_tune_steps"),
        ("lava_fig7_interpolation", {"env": "moon"}, "lava_fig7_interpolation.env"),
        ("lava_fig7_interpolation", {"env": "lava_file", "layout_file": ""}, "lava_fig7_interpolation.layout_file"),
        ("lava_fig3_learning_curves", {"forms": ["q"]}, "lava_fig3_learning_curves.forms"),
        ("lava_fig3_learning_curves", {"lava_goals": "no"}, "lava_fig3_learning_curves.lava_goals"),
        ("lava_fig3_learning_curves", {"env": "file", "layout_file": ""}, "lava_fig3_learning_curves.layout_file"),
    ],
)
def test_lava_fig3_fig7_bad_params_name_the_param(section, values, param):
    with pytest.raises(ConfigError, match=param.replace(".", r"\.")):
        from_mapping(SECTIONS[section], section, values)


def test_lava_fig7_empty_lists_and_bad_cell_inputs_name_the_param(tmp_path):
    with pytest.raises(ConfigError, match=r"lava_fig7_interpolation\.forms"):
        interpolation.LavaFig7Config(forms=())
    with pytest.raises(ConfigError, match=r"lava_fig7_interpolation\.archs"):
        interpolation.LavaFig7Config(archs=())
    with pytest.raises(ConfigError, match=r"lava_fig7_interpolation\.layout_file: .*no such layout file"):
        interpolation.lava_fig7_cell(
            interpolation.LavaFig7Config(env="lava_file", layout_file=str(tmp_path / "none.txt"), seeds=1), 20
        )
    bad = tmp_path / "bad.txt"
    bad.write_text("E.X\n..D\n")
    with pytest.raises(ConfigError, match=r"lava_fig3_learning_curves\.layout_file: .*unknown character"):
        curves.fig3_cell(curves.LavaFig3Config(env="lava_file", layout_file=str(bad), seeds=1, steps=2), "e2e_dot")
    with pytest.raises(ConfigError, match=r"lava_fig7_interpolation\.rank"):
        interpolation.lava_fig7_cell(
            interpolation.LavaFig7Config(env="lava_file", layout_file=_tiny_layout(tmp_path), seeds=1), 20
        )
    with pytest.raises(ConfigError, match=r"lava_fig7_interpolation\.samples"):
        interpolation.lava_fig7_cell(interpolation.LavaFig7Config(seeds=1, hidden=8), 0)


def test_lava_goals_are_excluded_by_hand(tmp_path):
    world = experiment_world("lava_fig7_interpolation", "lava_file", _tiny_layout(tmp_path), 0.9)
    assert world.n_states == 8 and world.lava.tolist() == [False, False, True] + [False] * 5
    np.testing.assert_array_equal(world.goal_candidates(lava_goals=False), [0, 1, 3, 4, 5, 6, 7])
    np.testing.assert_array_equal(world.goal_candidates(lava_goals=True), np.arange(8))
    for seed in range(5):
        train, test = split_candidates(world.goal_candidates(False), 0.5, seed, "s")
        assert len(train) == 4 and len(test) == 3  # round(0.5 * 7) = 4 of the 7 non-lava states
        assert sorted([*train, *test]) == [0, 1, 3, 4, 5, 6, 7] and 2 not in train and 2 not in test
        # lava goals counted: the split of every state, seeded as before (np.random.default_rng(seed))
        train_all, _ = split_candidates(world.goal_candidates(True), 0.5, seed, "s")
        np.testing.assert_array_equal(train_all, np.sort(np.random.default_rng(seed).permutation(8)[:4]))
    cfg = interpolation.LavaFig7Config(env="lava_file", layout_file=_tiny_layout(tmp_path), rank=2, seeds=2, hidden=8)
    rows = interpolation.lava_fig7_cell(cfg, 40)
    assert all(r["n_train_goals"] == 4 and r["n_test_goals"] == 3 for r in rows)
    rows_lava = interpolation.lava_fig7_cell(interpolation.LavaFig7Config(**{**cfg.__dict__, "lava_goals": True}), 40)
    assert all(r["n_train_goals"] == 4 and r["n_test_goals"] == 4 for r in rows_lava)


def test_lava_fig7_rows_per_seed_form_arch_reproducible_with_floors():
    cfg = interpolation.LavaFig7Config(seeds=2, hidden=8)
    a, b = interpolation.lava_fig7_cell(cfg, 100), interpolation.lava_fig7_cell(cfg, 100)
    assert len(a) == 2 * 2 * 2 and same_rows(a, b)
    assert [(r["seed"], r["form"], r["arch"]) for r in a] == [
        (s, f, arch) for s in (0, 1) for f in ("V", "Q") for arch in ("two_stream", "partially_symmetric")
    ]
    for r in a:
        assert r["samples"] == 100 and r["steps"] == 5 and r["lava_goals"] is False
        assert r["n_train_goals"] + r["n_test_goals"] == 27  # the 27 non-lava states of one_room_7x7
        for split in ("train", "test"):
            assert r[f"floor_random_{split}"] == pytest.approx(0.0, abs=1e-9)
            assert np.isfinite(r[f"floor_goal_blind_{split}"]) and np.isfinite(r[f"policy_quality_{split}"])
            assert np.isnan(r[f"floor_lookahead_zero_{split}"]) == (r["form"] == "Q")
            if r["form"] == "Q":
                assert r[f"mse_q_{split}"] == r[f"mse_{split}"]
    # a seed's rows do not depend on the other seeds: the same seed alone gives the same row
    solo = interpolation.lava_fig7_cell(interpolation.LavaFig7Config(seeds=1, hidden=8), 100)
    drop = lambda rows: [{k: v for k, v in r.items() if k != "seeds"} for r in rows]  # noqa: E731
    assert same_rows(drop(solo), drop(a[:4]))


def test_scores_of_the_truth_are_perfect():
    world = make_world("one_room_7x7", None, 0.9)
    q_star = world.q_star
    goals = world.goal_candidates(False)
    splits = {"all": goals}
    for form in ("V", "Q"):
        s = split_scores(values_of_form(q_star, form), form, q_star, world.mdp, splits, 0.05, acted_mse=True)
        assert s["mse_all"] == 0.0 and s["mse_q_all"] == pytest.approx(0.0, abs=1e-20)
        assert s["policy_quality_all"] == pytest.approx(1.0)
    assert data_matrix(q_star, goals[:3], "V").shape == (world.n_states, 3)
    assert data_matrix(q_star, goals[:3], "Q").shape == (world.n_states * 4, 3)


def test_lava_fig3_forms_reproducible_with_floors(tmp_path):
    cfg = curves.LavaFig3Config(**TINY3)
    rows_a, times_a = curves.fig3_cell(cfg, "two_stage_dot")
    rows_b, _ = curves.fig3_cell(cfg, "two_stage_dot")
    assert same_rows(rows_a, rows_b)
    assert [(r["form"], r["step"]) for r in rows_a] == [("V", 10), ("V", 20), ("Q", 10), ("Q", 20)]
    assert [(t["form"], t["step"]) for t in times_a] == [("V", 10), ("V", 20), ("Q", 10), ("Q", 20)]
    assert all(np.isfinite(r["floor_goal_blind_test"]) and "seconds" not in r for r in rows_a)
    # a user's LavaWorld layout as the world
    user = curves.LavaFig3Config(
        **{**TINY3, "forms": ("V",)}, env="lava_file", layout_file=_tiny_layout(tmp_path), rank=2
    )
    rows, _ = curves.fig3_cell(user, "e2e_concat")
    assert rows[0]["env"] == "lava_file" and rows[0]["n_train_goals"] == 4 and rows[0]["n_test_goals"] == 3


def test_lava_fig3_fig7_plots_draw_forms_archs_and_floors(tmp_path):
    rows7 = interpolation.lava_fig7_cell(interpolation.LavaFig7Config(seeds=2, hidden=8), 40)
    rows7 += interpolation.lava_fig7_cell(interpolation.LavaFig7Config(seeds=2, hidden=8), 100)
    P.fig7(tmp_path / "fig7.png", rows7)
    rows3, times3 = curves.fig3_cell(curves.LavaFig3Config(**TINY3), "e2e_dot")
    P.fig3(tmp_path / "fig3.png", rows3, times3)
    assert _is_png(tmp_path / "fig7.png") and _is_png(tmp_path / "fig3.png")
