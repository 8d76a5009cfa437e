"""The bootstrapping protocols, uvfa.experiments.bootstrapping (Fig. 11) and uvfa.experiments.reachability
(supplement D; fig12_bootstrap's cells: tests/test_transfer.py): configs, cells (tiny sizes), the figD worlds and
inputs, aggregation (uvfa.plots.bootstrap)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from uvfa.core.errors import ConfigError
from uvfa.core.metrics import pair_policy_quality, q_from_afterstate
from uvfa.envs import FOUR_ROOMS_8X8, LAVA_2X10_PORTAL_ENTRIES, OPEN_GRID_8X8, entries_moved
from uvfa.envs.world import World, make_world, world_from_text
from uvfa.experiments import bootstrapping as B
from uvfa.experiments import reachability as R
from uvfa.experiments import transfer as T
from uvfa.experiments.common import model_q
from uvfa.plots.bootstrap import fig11_series, figD_series


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


TINY = dict(hidden=8, rank=3, history_steps=300, episode_length=30)
F11 = B.Fig11Config(layout="one_room_7x7", seeds=2, steps=15, models=("literal",), **TINY)
F12 = T.Fig12BootstrapConfig(layout="one_room_7x7", seeds=(0,), pretrain_steps=15, max_samples=100, **TINY)
FD = R.FigDConfig(seeds=1, steps=10, eval_every=5, **TINY)


def figd_inputs(name: str, cfg: R.FigDConfig = FD) -> tuple[World, np.ndarray]:
    """figD world ``name`` and its inputs, as figD_cell builds them."""
    world = R.figd_world(name, cfg.gamma)
    return world, R.figd_inputs(world, cfg)


def lava(name: str = "one_room_7x7") -> tuple[World, np.ndarray]:
    """A built-in world and its pixel inputs, as fig11_cell builds them."""
    world = make_world(name, None, 0.9)
    return world, world.features("observation")


@pytest.mark.parametrize(
    "cfg,change,param",
    [
        (F11, dict(held_out_fractions=(0.1, 1.0)), "fig11_bootstrap.held_out_fractions"),
        (F11, dict(seeds=0), "fig11_bootstrap.seeds"),
        (F11, dict(h="cosine"), "fig11_bootstrap.h"),
        (F11, dict(lr=0.0), "fig11_bootstrap.lr"),
        (F11, dict(gamma=1.0), "fig11_bootstrap.gamma"),
        (F11, dict(goal_batch=-1), "fig11_bootstrap.goal_batch"),
        (F11, dict(layout="nowhere"), "fig11_bootstrap.layout"),
        (F12, dict(seeds=(0, -1)), "fig12_bootstrap.seeds"),
        (F12, dict(train_goal_fraction=1.0), "fig12_bootstrap.train_goal_fraction"),
        (F12, dict(max_samples=0), "fig12_bootstrap.max_samples"),
        (F12, dict(target_update_every=-2), "fig12_bootstrap.target_update_every"),
        (FD, dict(runs=("four_rooms_8x8/dq",)), "figD_embeddings.runs"),
        (FD, dict(runs=("mars/q",)), "figD_embeddings.runs"),
        (FD, dict(grid_features="pixels"), "figD_embeddings.grid_features"),
        (FD, dict(eval_every=0), "figD_embeddings.eval_every"),
        (FD, dict(inputs="centred"), "figD_embeddings.inputs"),
        (FD, dict(lr_decay_from=1.5), "figD_embeddings.lr_decay_from"),
        (FD, dict(lr_final=0.0), "figD_embeddings.lr_final"),
        (FD, dict(lr_final=2.0), "figD_embeddings.lr_final"),
    ],
)
def test_bad_values_name_the_param(cfg, change, param):
    cfg.validate()
    with pytest.raises(ConfigError, match=f"^{param.replace('.', '[.]')}:"):
        replace(cfg, **change).validate()


def test_standardised_by_hand():
    x = np.array([[0.0, 1.0, 2.0], [0.0, 3.0, 2.0], [0.0, 5.0, 2.0]])
    z = R.standardised(x)
    s = np.sqrt(8.0 / 3.0)  # population std of 1, 3, 5
    np.testing.assert_allclose(z, [[0.0, -2.0 / s, 0.0], [0.0, 0.0, 0.0], [0.0, 2.0 / s, 0.0]], rtol=1e-6)
    assert z.dtype == np.float32
    for bad in (np.zeros(3), np.zeros((0, 2))):
        with pytest.raises(ValueError, match="x must be"):
            R.standardised(bad)


def test_entries_moved_by_hand():
    text = "E.\n.D\n\n.E\nD.\n"
    assert entries_moved(text, ((0, 1), (1, 1))) == ".E\n.D\n\n..\nDE\n"
    for entries, match in ((((0, 1),), "1 entry cells for a layout of 2 rooms"), (((1, 1), (1, 1)), "room 0")):
        with pytest.raises(ValueError, match=match):
            entries_moved(text, entries)


def test_figd_inputs_raw_or_standardised():
    """raw: LavaWorld's binary pixel channels as they are; standardised: every column mean 0 and variance 1 over the
    states (or 0 where constant), the same states and Q*."""
    world, raw = figd_inputs("lava_2x10", replace(FD, inputs="raw"))
    _, std = figd_inputs("lava_2x10", FD)
    assert set(np.unique(raw)) == {0.0, 1.0}
    np.testing.assert_array_equal(raw, world.features("observation"))
    np.testing.assert_allclose(std.mean(axis=0), 0.0, atol=1e-5)
    varying = raw.std(axis=0) > 0
    np.testing.assert_allclose(std[:, varying].std(axis=0), 1.0, rtol=1e-4)
    assert not std[:, ~varying].any()
    assert std.dtype == raw.dtype == np.float32


def test_defaults_validate_and_match_the_paper():
    for cls in (B.Fig11Config, T.Fig12Config, T.Fig12BootstrapConfig, R.FigDConfig):
        cls().validate()
    assert B.Fig11Config().steps == 10_000 and B.Fig11Config().seeds >= 5
    assert B.Fig11Config().held_out_fractions[0] == 0.0 and B.Fig11Config().held_out_fractions[-1] == 0.9
    assert T.Fig12BootstrapConfig().rank == 15 and T.Fig12BootstrapConfig().layout == "three_rooms_7x7"


def test_fig11_cell_rows_and_determinism():
    rows = B.fig11_cell(F11, 0.5)
    assert len(rows) == 2 and [r["seed"] for r in rows] == [0, 1]
    for key in ("policy_quality", "policy_quality_held_out", "policy_quality_trained", "mse_held_out", "mse_trained"):
        assert all(math.isfinite(r[key]) for r in rows), key
    assert rows[0]["held_out_fraction"] == 0.5 and rows[0]["diverged_at"] == 0
    assert "held_out_fractions" not in rows[0]
    assert rows == B.fig11_cell(F11, 0.5)
    series = fig11_series(rows + B.fig11_cell(F11, 0.0))
    assert list(series) == ["literal"]
    assert list(series["literal"]["held_out_fraction"]) == [0.0, 0.5]
    assert np.isnan(series["literal"]["mse_held_out"]["mean"][0])  # nothing held out at 0


def test_fig11_cell_trains_every_model_on_the_same_pairs():
    both = replace(F11, seeds=1, models=("da_shared", "literal"))
    rows = B.fig11_cell(both, 0.5)
    assert [r["model"] for r in rows] == ["da_shared", "literal"] and "models" not in rows[0]
    # the literal model's row is the one a literal-only cell gives: the models do not share draws
    (alone,) = B.fig11_cell(replace(F11, seeds=1), 0.5)
    assert rows[1] == {**alone, "model": "literal"}
    # the shared D_A model acts through the model, Q(s, a, g) = V(T_a(s), g): scores from model_q
    assert all(math.isfinite(r["policy_quality_held_out"]) for r in rows)
    series = fig11_series(rows)
    assert sorted(series) == ["da_shared", "literal"]
    with pytest.raises(ConfigError, match="fig11_bootstrap.models"):
        replace(F11, models=("da",))


def test_fig11_cell_records_divergence():
    cfg = replace(F11, seeds=1)
    object.__setattr__(cfg, "lr", 1e38)
    orig = B.boot_config
    try:
        B.boot_config = lambda c, steps: _planted(orig(replace(c, lr=0.005), steps))
        (row,) = B.fig11_cell(cfg, 0.2)
    finally:
        B.boot_config = orig
    # the first update makes the weights non-finite; the parameters are checked every check_every (50) updates,
    # so the second update's non-finite loss is what reports it
    assert row["diverged_at"] == 2 and math.isnan(row["policy_quality"])


def _planted(boot):
    object.__setattr__(boot, "lr", float("inf"))
    return boot


def test_figd_worlds_are_registry_worlds_with_hand_computed_inputs():
    tiny = world_from_text("gridworld", " w\n  \n", 0.9)  # 2 x 2, wall top right: states (0, 0), (1, 0), (1, 1)
    onehot = R.figd_inputs(tiny, replace(FD, inputs="raw"))
    np.testing.assert_array_equal(onehot, np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=np.float32))
    coords = R.figd_inputs(tiny, replace(FD, inputs="raw", grid_features="coords"))
    np.testing.assert_array_equal(coords, np.array([[0, 0], [1, 0], [1, 1]], dtype=np.float32))
    assert onehot.dtype == coords.dtype == np.float32
    world, x = lava()
    assert world.kind == "lavaworld"
    np.testing.assert_array_equal(x, world.observations.reshape(world.n_states, -1))
    assert x.dtype == np.float32
    # every figD env is an entry of the one registry, the world its layout draws
    assert set(R.FIGD_ENVS) == {"four_rooms_8x8", "lava_2x10", "lava_2x10_portal", "open_grid_8x8"}
    for name, registered in R.FIGD_ENVS.items():
        world = R.figd_world(name, 0.9)
        assert isinstance(world, World) and world.text == make_world(registered, None, 0.9).text
    for name, text in (("four_rooms_8x8", FOUR_ROOMS_8X8), ("open_grid_8x8", OPEN_GRID_8X8)):
        assert R.figd_world(name, 0.9).text == world_from_text("gridworld", text, 0.9).text
    rooms = [room.splitlines() for room in R.figd_world("lava_2x10_portal", 0.9).text.split("\n\n")]
    assert [rooms[k][r][c] for k, (r, c) in enumerate(LAVA_2X10_PORTAL_ENTRIES)] == ["E", "E"]


def test_pair_policy_quality_of_q_star_is_one():
    world = R.figd_world("open_grid_8x8", 0.9)
    n, mdp, q_star = world.n_states, world.mdp, world.q_star
    goals = np.arange(n)
    mask = np.random.default_rng(0).random((n, n)) < 0.3
    assert pair_policy_quality(q_star, q_star, mdp, goals, 0.05, mask) == pytest.approx(1.0)
    flat = np.zeros_like(q_star)
    assert pair_policy_quality(flat, q_star, mdp, goals, 0.05, mask) == pytest.approx(0.0, abs=1e-9)


def test_afterstate_q_is_exact_for_the_optimum():
    world, _ = lava()
    n, mdp = world.n_states, world.mdp
    w = np.where(np.eye(n, dtype=bool), 1.0, mdp.gamma_ext[None, :] * world.q_star.max(axis=2))
    assert np.allclose(q_from_afterstate(w, mdp), world.q_star)


def test_figD_cell_rows_extras_and_determinism():
    rows, extras = R.figD_cell(FD, "four_rooms_8x8/da_shared")
    assert [r["step"] for r in rows] == [0, 5, 10]
    assert math.isnan(rows[0]["plane_r2"]) and math.isfinite(rows[-1]["plane_r2"])
    assert extras["embeddings"].shape == (1, 53, 3) and extras["projection"].shape == (1, 53, 2)
    assert extras["cells"].shape == (53, 3)  # room, row, col
    rows2, extras2 = R.figD_cell(FD, "four_rooms_8x8/da_shared")
    assert rows == rows2 and np.array_equal(extras["projection"], extras2["projection"])
    rows_q, extras_q = R.figD_cell(FD, "open_grid_8x8/q")
    assert extras_q["embeddings"].shape == (1, 64, 3) and all(r["model"] == "q" for r in rows_q)
    assert set(figD_series(rows + rows_q)) == {"four_rooms_8x8/da_shared", "open_grid_8x8/q"}


def test_figD_lava_goals_decides_which_goals_are_trained_and_scored():
    """lava_goals false: the goals are the 130 non-lava states of the 2-room 10x10 LavaWorld (every one drawn each
    update at goal_batch >= G, so samples = step x batch x 130), and the step-0 score is the policy quality of the
    initial model over those goals alone; true: all 159 states."""
    from uvfa.core.policy import policy_quality
    from uvfa.models.reachability import build_model

    world, x = figd_inputs("lava_2x10")
    non_lava = np.flatnonzero(~world.lava)
    assert (len(non_lava), world.n_states) == (130, 159)
    for lava_goals, n_goals in ((False, 130), (True, 159)):
        cfg = replace(FD, steps=2, eval_every=2, goal_batch=1000, batch_size=3, lava_goals=lava_goals)
        rows, _ = R.figD_cell(cfg, "lava_2x10-ds_shared")
        assert [r["samples"] for r in rows] == [0, 2 * 3 * n_goals]
        goals = non_lava if not lava_goals else np.arange(159)
        model = build_model(
            "ds_shared", x.shape[1], 4, cfg.rank, cfg.hidden, cfg.gamma, torch.Generator().manual_seed(0)
        )
        q_hat = model_q(model, x, x[goals], world.mdp)
        expected = np.nanmean(policy_quality(q_hat, world.q_star[goals], world.mdp, goals, cfg.tau))
        assert rows[0]["policy_quality"] == pytest.approx(expected, rel=1e-9)


def test_plane_r2_and_pca():
    cells = R.figd_world("open_grid_8x8", 0.9).cells[:, 1:].astype(float)
    rot = np.array([[0.6, -0.8], [0.8, 0.6]])
    e = np.column_stack([cells @ rot.T * 3.0, 0.01 * np.random.default_rng(0).standard_normal((64, 2))])
    proj, frac = R.pca_2d(e)
    assert R.plane_r2(proj, cells) == pytest.approx(1.0, abs=1e-4) and frac.sum() > 0.99
    noise = np.random.default_rng(1).standard_normal((64, 5))
    assert R.plane_r2(R.pca_2d(noise)[0], cells) < 0.5


def test_four_rooms_8x8_layout():
    world = make_world("four_rooms_8x8", None, 0.9)
    assert world.terrain.shape == (1, 8, 8) and world.n_states == 53
    assert np.all(world.q_star.max(axis=2) > 0)  # every state reaches every goal


def _lava_run(name: str, **learner):
    """30 updates of model ``name`` on the 1-room LavaWorld (a quarter of the pairs held out); (state dict, losses)."""
    from uvfa.learn.bootstrap import BootstrapConfig, held_out_pairs, train_bootstrap

    world, x = lava()
    hist = B.history_for(world, 500, 50, 0)
    held = held_out_pairs(world.n_states, world.n_states, 0.25, torch.Generator().manual_seed(1))
    model = B.fig11_model(replace(F11, hidden=16, rank=3), name, x.shape[1], world.n_actions, 0)
    curve = train_bootstrap(
        model,
        hist,
        x,
        x,
        np.arange(world.n_states),
        BootstrapConfig(**{"steps": 30, "batch_size": 6, "lr": 0.003, "goal_batch": 8, **learner}),
        generator=torch.Generator().manual_seed(2),
        held_out=held,
        eval_every=10,
        next_state_table=world.mdp.next_state if model.form == "V" else None,
    )
    return model.state_dict(), curve.loss


@pytest.mark.parametrize("name", ["da_shared", "literal"])
def test_fused_adam_is_the_per_parameter_loop_to_rounding(name):
    """fused_adam changes the kernel, not the update rule: from the same weights and gradients, five steps of each
    agree to float rounding (not bit for bit: the kernels round differently), and 30 updates of training give the
    same losses to within 1%. Trained weights are not compared: Adam divides each step by the gradient's own size,
    so a rounding-level difference in a near-zero gradient moves that weight by up to 2 lr a step (on an AMD EPYC
    a bias of da_shared ended 0.00125 apart, 2%, after 30 updates at lr 0.003)."""
    from uvfa.learn.training import adam

    world, x = lava()
    models = [B.fig11_model(replace(F11, hidden=16, rank=3), name, x.shape[1], world.n_actions, 0) for _ in range(2)]
    gen = torch.Generator().manual_seed(5)
    grads = [[torch.randn(p.shape, generator=gen) for p in models[0].parameters()] for _ in range(5)]
    for model, fused in zip(models, (True, False)):
        opt = adam(list(model.parameters()), 0.003, fused)
        for step in grads:
            for p, g in zip(model.parameters(), step):
                p.grad = g.clone()
            opt.step()
    a, b = (m.state_dict() for m in models)
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=1e-5, atol=1e-7)
    (_, loss_a), (_, loss_b) = (_lava_run(name, fused_adam=f) for f in (True, False))
    np.testing.assert_allclose(loss_a, loss_b, rtol=1e-2, atol=1e-7)


@pytest.mark.parametrize("name", ["da_shared", "q"])
def test_every_state_once_when_the_minibatch_outnumbers_the_states(name):
    """A minibatch of 40 transitions passes 40 x 5 (V form, its next states under the model, and the entered ones) or
    40 x 2 (Q form) state rows, more than the 1-room LavaWorld's states: the update then computes every state's values
    once and reads its rows, which is the straightforward update's arithmetic to float rounding (the row count of a
    matrix product can change its rounding): the first loss to 1e-6, 30 updates' losses to 1%."""
    n_states = lava()[0].n_states
    assert 40 * 2 > n_states
    (_, loss_a), (_, loss_b) = (_lava_run(name, batch_size=40, reuse_psi=r) for r in (True, False))
    np.testing.assert_allclose(loss_a[0], loss_b[0], rtol=1e-6)
    np.testing.assert_allclose(loss_a, loss_b, rtol=1e-2, atol=1e-7)


@pytest.mark.parametrize("name", ["da_shared", "ds_unshared", "q", "literal"])
def test_one_psi_pass_per_update_gives_the_same_model_bit_for_bit(name):
    """reuse_psi (psi of the k goals once per update, its detached copy for the target) is the straightforward
    two-pass update's arithmetic: the same weights and curve, compared exactly."""
    (a, loss_a), (b, loss_b) = (_lava_run(name, reuse_psi=r) for r in (True, False))
    assert all(torch.equal(a[k], b[k]) for k in a) and np.array_equal(loss_a, loss_b)
