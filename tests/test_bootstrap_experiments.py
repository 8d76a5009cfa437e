"""uvfa.experiments.bootstrap: configs, cells (tiny sizes), transfer start, aggregation."""

from __future__ import annotations

import io
import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from uvfa.core.errors import ConfigError
from uvfa.core.truth import value_iteration
from uvfa.envs.world import World
from uvfa.experiments import bootstrap as bx


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


TINY = dict(hidden=8, rank=3, history_steps=300, episode_length=30)
F11 = bx.Fig11Config(layout="one_room_7x7", seeds=2, steps=15, models=("literal",), **TINY)
F12 = bx.Fig12BootstrapConfig(layout="one_room_7x7", seeds=(0,), pretrain_steps=15, max_samples=100, **TINY)
FD = bx.FigDConfig(seeds=1, steps=10, eval_every=5, **TINY)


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
    z = bx.standardised(x)
    s = np.sqrt(8.0 / 3.0)  # population std of 1, 3, 5
    np.testing.assert_allclose(z, [[0.0, -2.0 / s, 0.0], [0.0, 0.0, 0.0], [0.0, 2.0 / s, 0.0]], rtol=1e-6)
    assert z.dtype == np.float32
    for bad in (np.zeros(3), np.zeros((0, 2))):
        with pytest.raises(ValueError, match="x must be"):
            bx.standardised(bad)


def test_entries_moved_by_hand():
    text = "E.\n.D\n\n.E\nD.\n"
    assert bx.entries_moved(text, ((0, 1), (1, 1))) == ".E\n.D\n\n..\nDE\n"
    for entries, match in ((((0, 1),), "1 entry cells for a layout of 2 rooms"), (((1, 1), (1, 1)), "room 0")):
        with pytest.raises(ValueError, match=match):
            bx.entries_moved(text, entries)


def test_figd_inputs_raw_or_standardised():
    """raw: LavaWorld's binary pixel channels as they are; standardised: every column mean 0 and variance 1 over the
    states (or 0 where constant), the same states and Q*."""
    raw = bx.figd_problem("lava_2x10", replace(FD, inputs="raw"))
    std = bx.figd_problem("lava_2x10", FD)
    assert set(np.unique(raw.x)) == {0.0, 1.0}
    np.testing.assert_array_equal(std.q_star, raw.q_star)
    np.testing.assert_allclose(std.x.mean(axis=0), 0.0, atol=1e-5)
    varying = raw.x.std(axis=0) > 0
    np.testing.assert_allclose(std.x[:, varying].std(axis=0), 1.0, rtol=1e-4)
    assert not std.x[:, ~varying].any()


def test_defaults_validate_and_match_the_paper():
    for cls in bx.EXPERIMENTS.values():
        cls().validate()
    assert bx.Fig11Config().steps == 10_000 and bx.Fig11Config().seeds >= 5
    assert bx.Fig11Config().held_out_fractions[0] == 0.0 and bx.Fig11Config().held_out_fractions[-1] == 0.9
    assert bx.Fig12BootstrapConfig().rank == 15 and bx.Fig12BootstrapConfig().layout == "three_rooms_7x7"


def test_fig11_cell_rows_and_determinism():
    rows = bx.fig11_cell(F11, 0.5)
    assert len(rows) == 2 and [r["seed"] for r in rows] == [0, 1]
    for key in ("policy_quality", "policy_quality_held_out", "policy_quality_trained", "mse_held_out", "mse_trained"):
        assert all(math.isfinite(r[key]) for r in rows), key
    assert rows[0]["held_out_fraction"] == 0.5 and rows[0]["diverged_at"] == 0
    assert "held_out_fractions" not in rows[0]
    assert rows == bx.fig11_cell(F11, 0.5)
    series = bx.fig11_series(rows + bx.fig11_cell(F11, 0.0))
    assert list(series) == ["literal"]
    assert list(series["literal"]["held_out_fraction"]) == [0.0, 0.5]
    assert np.isnan(series["literal"]["mse_held_out"]["mean"][0])  # nothing held out at 0


def test_fig11_cell_trains_every_model_on_the_same_pairs():
    both = replace(F11, seeds=1, models=("da_shared", "literal"))
    rows = bx.fig11_cell(both, 0.5)
    assert [r["model"] for r in rows] == ["da_shared", "literal"] and "models" not in rows[0]
    # the literal model's row is the one a literal-only cell gives: the models do not share draws
    (alone,) = bx.fig11_cell(replace(F11, seeds=1), 0.5)
    assert rows[1] == {**alone, "model": "literal"}
    # the shared D_A model acts through the model, Q(s, a, g) = V(T_a(s), g): scores from model_q
    assert all(math.isfinite(r["policy_quality_held_out"]) for r in rows)
    series = bx.fig11_series(rows)
    assert sorted(series) == ["da_shared", "literal"]
    with pytest.raises(ConfigError, match="fig11_bootstrap.models"):
        replace(F11, models=("da",))


def test_fig11_cell_records_divergence():
    cfg = replace(F11, seeds=1)
    object.__setattr__(cfg, "lr", 1e38)
    import uvfa.experiments.bootstrap as mod

    orig = mod._boot_config
    try:
        mod._boot_config = lambda c, steps: _planted(orig(replace(c, lr=0.005), steps))
        (row,) = bx.fig11_cell(cfg, 0.2)
    finally:
        mod._boot_config = orig
    # the first update makes the weights non-finite; the parameters are checked every check_every (50) updates,
    # so the second update's non-finite loss is what reports it
    assert row["diverged_at"] == 2 and math.isnan(row["policy_quality"])


def _planted(boot):
    object.__setattr__(boot, "lr", float("inf"))
    return boot


def test_experiment_worlds_are_worlds_with_hand_computed_inputs():
    text = " w\n  \n"  # 2 x 2, wall top right: states (0, 0), (1, 0), (1, 1)
    onehot = bx.grid_problem("tiny", text, 0.9)
    assert isinstance(onehot.world, World) and onehot.world.kind == "gridworld"
    np.testing.assert_array_equal(onehot.x, np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=np.float32))
    coords = bx.grid_problem("tiny", text, 0.9, "coords")
    np.testing.assert_array_equal(coords.x, np.array([[0, 0], [1, 0], [1, 1]], dtype=np.float32))
    assert onehot.x.dtype == coords.x.dtype == np.float32
    np.testing.assert_array_equal(onehot.q_star, value_iteration(onehot.world.mdp, np.arange(3)))
    lava = bx.lava_problem("one_room_7x7", 0.9)
    assert isinstance(lava.world, World) and lava.world.kind == "lavaworld"
    np.testing.assert_array_equal(lava.x, lava.world.observations.reshape(lava.world.n_states, -1))
    assert lava.x.dtype == np.float32
    for name in bx.FIGD_ENVS:
        assert isinstance(bx.figd_problem(name, FD).world, World)


def test_pair_policy_quality_of_q_star_is_one():
    prob = bx.grid_problem("open", bx.OPEN_GRID_8X8, 0.9)
    n, mdp = prob.world.n_states, prob.world.mdp
    goals = np.arange(n)
    mask = np.random.default_rng(0).random((n, n)) < 0.3
    assert bx.pair_policy_quality(prob.q_star, prob.q_star, mdp, goals, 0.05, mask) == pytest.approx(1.0)
    flat = np.zeros_like(prob.q_star)
    assert bx.pair_policy_quality(flat, prob.q_star, mdp, goals, 0.05, mask) == pytest.approx(0.0, abs=1e-9)


def test_afterstate_q_is_exact_for_the_optimum():
    prob = bx.lava_problem("one_room_7x7", 0.9)
    n, mdp = prob.world.n_states, prob.world.mdp
    w = np.where(np.eye(n, dtype=bool), 1.0, mdp.gamma_ext[None, :] * prob.q_star.max(axis=2))
    assert np.allclose(bx.q_from_afterstate(w, mdp), prob.q_star)


def test_fig12_schedule():
    steps, per = bx.fig12_schedule(bx.Fig12BootstrapConfig(), 40)
    assert per == 20 and steps[0] == 0 and steps[-1] * per == 100_000
    assert np.all(np.diff(steps) > 0)


def test_transfer_starts_from_the_saved_exact_weights():
    prob = bx.lava_problem(F12.layout, F12.gamma)
    pre = bx.fig12_pretrain(F12, 0, prob)
    buf = io.BytesIO()
    torch.save(pre.state_dict(), buf)  # as a stage would save the UVFA
    buf.seek(0)
    saved = torch.load(buf)
    start = bx.fig12_start_model(F12, prob, 0, saved)
    for (k, p), (k2, q) in zip(pre.state_dict().items(), start.state_dict().items()):
        assert k == k2 and torch.equal(p, q)
    scratch = bx.fig12_start_model(F12, prob, 0, None)
    assert any(not torch.equal(p, q) for p, q in zip(pre.state_dict().values(), scratch.state_dict().values()))
    rows = bx.fig12_continue(F12, 0, saved, prob)
    _, test = bx.fig12_split(F12, prob.world.n_states, 0)
    zero = bx.scores(bx.q_table(pre, prob.x, prob.x[test]), prob.q_star[test], prob.world.mdp, test, F12.tau)
    assert rows[0]["samples"] == 0 and rows[0]["method"] == "transfer"
    assert rows[0]["policy_quality_test"] == zero["policy_quality"] and rows[0]["mse_test"] == zero["mse"]


def test_fig12_cell_rows_and_determinism():
    rows = bx.fig12_cell(F12, 0)
    methods = [r["method"] for r in rows]
    assert set(methods) == {"transfer", "scratch"} and methods.count("transfer") == methods.count("scratch")
    assert rows == bx.fig12_cell(F12, 0)
    series = bx.fig12_series(rows)
    assert set(series) == {"transfer", "scratch"} and series["transfer"]["samples"][-1] == 100


def test_figD_cell_rows_extras_and_determinism():
    rows, extras = bx.figD_cell(FD, "four_rooms_8x8/da_shared")
    assert [r["step"] for r in rows] == [0, 5, 10]
    assert math.isnan(rows[0]["plane_r2"]) and math.isfinite(rows[-1]["plane_r2"])
    assert extras["embeddings"].shape == (1, 53, 3) and extras["projection"].shape == (1, 53, 2)
    assert extras["cells"].shape == (53, 3)  # room, row, col
    rows2, extras2 = bx.figD_cell(FD, "four_rooms_8x8/da_shared")
    assert rows == rows2 and np.array_equal(extras["projection"], extras2["projection"])
    rows_q, extras_q = bx.figD_cell(FD, "open_grid_8x8/q")
    assert extras_q["embeddings"].shape == (1, 64, 3) and all(r["model"] == "q" for r in rows_q)
    assert set(bx.figD_series(rows + rows_q)) == {"four_rooms_8x8/da_shared", "open_grid_8x8/q"}


def test_figD_lava_goals_decides_which_goals_are_trained_and_scored():
    """lava_goals false: the goals are the 130 non-lava states of the 2-room 10x10 LavaWorld (every one drawn each
    update at goal_batch >= G, so samples = step x batch x 130), and the step-0 score is the policy quality of the
    initial model over those goals alone; true: all 159 states."""
    from uvfa.core.policy import policy_quality
    from uvfa.models.reachability import build_model

    prob = bx.figd_problem("lava_2x10", FD)
    non_lava = np.flatnonzero(~prob.world.lava)
    assert (len(non_lava), prob.world.n_states) == (130, 159)
    for lava_goals, n_goals in ((False, 130), (True, 159)):
        cfg = replace(FD, steps=2, eval_every=2, goal_batch=1000, batch_size=3, lava_goals=lava_goals)
        rows, _ = bx.figD_cell(cfg, "lava_2x10-ds_shared")
        assert [r["samples"] for r in rows] == [0, 2 * 3 * n_goals]
        goals = non_lava if not lava_goals else np.arange(159)
        model = build_model(
            "ds_shared", prob.x.shape[1], 4, cfg.rank, cfg.hidden, cfg.gamma, torch.Generator().manual_seed(0)
        )
        q_hat = bx.model_q(model, prob.x, prob.x[goals], prob.world.mdp)
        expected = np.nanmean(policy_quality(q_hat, prob.q_star[goals], prob.world.mdp, goals, cfg.tau))
        assert rows[0]["policy_quality"] == pytest.approx(expected, rel=1e-9)


def test_plane_r2_and_pca():
    prob = bx.grid_problem("open", bx.OPEN_GRID_8X8, 0.9)
    cells = prob.world.cells[:, 1:].astype(float)
    rot = np.array([[0.6, -0.8], [0.8, 0.6]])
    e = np.column_stack([cells @ rot.T * 3.0, 0.01 * np.random.default_rng(0).standard_normal((64, 2))])
    proj, frac = bx.pca_2d(e)
    assert bx.plane_r2(proj, cells) == pytest.approx(1.0, abs=1e-4) and frac.sum() > 0.99
    noise = np.random.default_rng(1).standard_normal((64, 5))
    assert bx.plane_r2(bx.pca_2d(noise)[0], cells) < 0.5


def test_four_rooms_8x8_layout():
    prob = bx.grid_problem("fr", bx.FOUR_ROOMS_8X8, 0.9)
    assert prob.world.terrain.shape == (1, 8, 8) and prob.world.n_states == 53
    assert np.all(prob.q_star.max(axis=2) > 0)  # every state reaches every goal


def _lava_run(name: str, **learner):
    """30 updates of model ``name`` on the 1-room LavaWorld (a quarter of the pairs held out); (state dict, losses)."""
    from uvfa.learn.bootstrap import BootstrapConfig, held_out_pairs, train_bootstrap

    prob = bx.lava_problem("one_room_7x7", 0.9)
    hist = bx.history_for(prob, 500, 50, 0)
    held = held_out_pairs(prob.world.n_states, prob.world.n_states, 0.25, torch.Generator().manual_seed(1))
    model = bx.fig11_model(replace(F11, hidden=16, rank=3), name, prob, 0)
    curve = train_bootstrap(
        model,
        hist,
        prob.x,
        prob.x,
        np.arange(prob.world.n_states),
        BootstrapConfig(**{"steps": 30, "batch_size": 6, "lr": 0.003, "goal_batch": 8, **learner}),
        generator=torch.Generator().manual_seed(2),
        held_out=held,
        eval_every=10,
        next_state_table=prob.world.mdp.next_state if model.form == "V" else None,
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

    prob = bx.lava_problem("one_room_7x7", 0.9)
    models = [bx.fig11_model(replace(F11, hidden=16, rank=3), name, prob, 0) for _ in range(2)]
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
    n_states = bx.lava_problem("one_room_7x7", 0.9).world.n_states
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
