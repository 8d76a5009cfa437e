"""uvfa.learn.training: e2e, two-stage (stage 1 targets + stage 2 regression), fine-tuning, data checks."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from uvfa.learn import training as training_module
from uvfa.learn.training import (
    LearningCurve,
    SupervisedData,
    data_from_table,
    factor_targets,
    fine_tune,
    mse,
    train_e2e,
    train_two_stage,
)
from uvfa.models.architectures import build_uvfa

A, HID = 3, 32


def gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


# A tiny hand-made low-rank V problem: 6 states and 5 goals with 2 features each,
# V[g, s] = u(g) . w(s), rank 2, values in [0, 1].
X_S = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0], [0.5, 0.5], [0.2, 0.8]], dtype=np.float32)
X_G = np.array([[0.0, 0.5], [1.0, 0.5], [0.5, 0.0], [0.5, 1.0], [0.3, 0.3]], dtype=np.float32)
U = np.stack([1.0 - 0.5 * X_G[:, 0], 0.5 * X_G[:, 1]], axis=1)  # (G, 2)
W = np.stack([0.2 + 0.6 * X_S[:, 0], X_S[:, 1]], axis=1)  # (S, 2)
V_TABLE = (U @ W.T).astype(np.float32)  # (G, S)


def v_data() -> SupervisedData:
    return data_from_table(V_TABLE, X_S, X_G)


def model_for(arch="two_stream", form="V", h="dot", n_s=2, n_g=2, rank=2, seed=0):
    return build_uvfa(arch, form, h, n_s, n_g, A, rank, hidden=HID, generator=gen(seed))


# --- data --------------------------------------------------------------------------------------


def test_data_from_table_entries():
    data = v_data()
    assert len(data) == 30
    assert data.action_idx is None
    for i in (0, 7, 29):
        assert data.target[i] == pytest.approx(float(V_TABLE[data.goal_idx[i], data.state_idx[i]]))
    q = np.arange(2 * 3 * A, dtype=np.float32).reshape(2, 3, A)
    mask = np.zeros_like(q, dtype=bool)
    mask[1, 2, 0] = mask[0, 1, 2] = True
    qd = data_from_table(q, np.zeros((3, 2)), np.zeros((2, 2)), mask=mask)
    assert sorted(zip(qd.goal_idx.tolist(), qd.state_idx.tolist(), qd.action_idx.tolist(), qd.target.tolist())) == [
        (0, 1, 2, 5.0),
        (1, 2, 0, 15.0),
    ]  # q[g, s, a] = 9 g + 3 s + a


@pytest.mark.parametrize(
    "change,match",
    [
        (dict(state_idx=[0, 1, 6]), "state_idx must index the rows of x_states"),
        (dict(state_idx=[0, 1, -1]), "state_idx must index the rows of x_states"),
        (dict(goal_idx=[0, 5, 1]), "goal_idx must index the rows of x_goals"),
        (dict(goal_idx=[0, 1]), "one value per entry"),
        (dict(target=[0.1, 0.2, 0.3, 0.4]), "one value per entry"),
        (dict(target=[0.1, float("nan"), 0.3]), "target has 1 NaN"),
        (dict(target=[0.1, float("inf"), 0.3]), "target has 1 NaN or infinite"),
        (dict(state_idx=[0.0, 1.0, 2.0]), "state_idx must hold integer indices"),
        (dict(goal_idx=[[0, 1, 2]]), "goal_idx must be 1-D"),
        (dict(x_states=np.full((6, 2), np.nan)), "x_states has 12 NaN"),
        (dict(x_goals=np.zeros(5)), "x_goals must be 2-D"),
        (dict(state_idx=np.array([], dtype=np.int64), goal_idx=np.array([], dtype=np.int64), target=[]), "no entries"),
        (dict(action_idx=[0, 1]), "one value per entry"),
        (dict(action_idx=[0, -1, 1]), "action_idx must be >= 0"),
    ],
)
def test_data_validation_errors(change, match):
    kwargs = dict(state_idx=[0, 1, 2], goal_idx=[0, 1, 2], target=[0.1, 0.2, 0.3], x_states=X_S, x_goals=X_G)
    kwargs.update(change)
    with pytest.raises(ValueError, match=match):
        SupervisedData(**kwargs)


def test_data_must_fit_the_model():
    data = v_data()
    with pytest.raises(ValueError, match="V form: the data must not have action_idx"):
        q_like = SupervisedData(
            data.state_idx, data.goal_idx, data.target, X_S, X_G, action_idx=torch.zeros(30, dtype=torch.long)
        )
        train_e2e(model_for(), q_like, 1, generator=gen(0))
    with pytest.raises(ValueError, match="Q form: the data needs action_idx"):
        train_e2e(model_for(form="Q"), data, 1, generator=gen(0))
    with pytest.raises(ValueError, match="action_idx must index the model's actions"):
        bad = SupervisedData(data.state_idx, data.goal_idx, data.target, X_S, X_G, action_idx=torch.full((30,), A))
        train_e2e(model_for(form="Q"), bad, 1, generator=gen(0))
    with pytest.raises(ValueError, match="x_states has 2 features, the model takes 3"):
        train_e2e(model_for(n_s=3), data, 1, generator=gen(0))


def test_loop_argument_errors():
    data, model = v_data(), model_for()
    with pytest.raises(ValueError, match="batch_size"):
        train_e2e(model, data, 5, generator=gen(0), batch_size=0)
    with pytest.raises(ValueError, match="lr must be"):
        train_e2e(model, data, 5, generator=gen(0), lr=-1.0)
    with pytest.raises(ValueError, match="steps must be"):
        train_e2e(model, data, -1, generator=gen(0))
    with pytest.raises(ValueError, match="generator must be"):
        train_e2e(model, data, 5, generator=0)


# --- end-to-end -----------------------------------------------------------------------------------


def test_e2e_lowers_mse_on_low_rank_problem():
    data, model = v_data(), model_for()
    before = mse(model, data)
    curve = train_e2e(model, data, 600, generator=gen(1), eval_fn=lambda m: mse(m, data), eval_every=100)
    after = mse(model, data)
    assert after < 0.05 * before
    assert after < 2e-3
    assert curve.metrics["eval"][-1] == pytest.approx(after)
    assert curve.loss[-1] < curve.loss[0]


@pytest.mark.parametrize("arch,h", [("concat", None), ("partially_symmetric", "distance"), ("symmetric", "dot")])
def test_e2e_trains_other_architectures(arch, h):
    data = v_data()
    model = model_for(arch=arch, h=h)
    before = mse(model, data)
    train_e2e(model, data, 400, generator=gen(2))
    assert mse(model, data) < 0.5 * before


def test_e2e_q_form_uses_the_entry_action():
    # Q[g, s, a] depends on a; only action a's output of each entry is trained
    q = np.stack([V_TABLE, 1.0 - V_TABLE, 0.5 * V_TABLE], axis=2)  # (G, S, A)
    data = data_from_table(q, X_S, X_G)
    model = model_for(form="Q")
    with torch.no_grad():
        table = model.table(torch.as_tensor(X_S), torch.as_tensor(X_G)).numpy()
    assert mse(model, data) == pytest.approx(float(np.mean((table - q) ** 2)), rel=1e-5)
    before = mse(model, data)
    train_e2e(model, data, 600, generator=gen(3))
    assert mse(model, data) < 0.1 * before


def test_e2e_deterministic_for_a_seed():
    data = v_data()
    runs = []
    for seed in (4, 4, 5):
        model = model_for(seed=0)
        curve = train_e2e(model, data, 50, generator=gen(seed), eval_every=10)
        runs.append((curve.loss, [p.detach().clone() for p in model.parameters()]))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert all(torch.equal(a, b) for a, b in zip(runs[0][1], runs[1][1]))
    assert not np.array_equal(runs[0][0], runs[2][0])


def test_curve_points_and_clock_exclude_eval(monkeypatch):
    """The curve's clock counts training only: each evaluation moves a fake clock by 100 s, none of it counted."""
    data, model = v_data(), model_for()
    now = [0.0]

    def clock() -> float:  # advances a little at every read, so training time is > 0
        now[0] += 0.001
        return now[0]

    monkeypatch.setattr(training_module.time, "perf_counter", clock)

    def slow_eval(m):
        now[0] += 100.0
        return {"a": 1.0, "b": 2.0}

    curve = train_e2e(model, data, 25, generator=gen(0), eval_fn=slow_eval, eval_every=10)
    assert isinstance(curve, LearningCurve)
    assert curve.step.tolist() == [10, 20, 25]
    assert np.all(np.diff(curve.seconds) >= 0) and curve.seconds[0] > 0
    assert curve.seconds[-1] < 1.0  # three evaluations of 100 s each are not counted
    assert curve.metrics["a"].tolist() == [1.0, 1.0, 1.0] and set(curve.metrics) == {"a", "b"}


def test_stop_fn_ends_training_early():
    data, model = v_data(), model_for()
    curve = train_e2e(model, data, 1000, generator=gen(0), eval_every=10, stop_fn=lambda point: point["step"] >= 30)
    assert curve.step.tolist() == [10, 20, 30]


# --- two-stage ----------------------------------------------------------------------------------


def test_factor_targets_shapes_and_product():
    m = V_TABLE.T  # (S, G) data matrix
    t = factor_targets(m, 2)
    assert t.phi.shape == (6, 2) and t.psi.shape == (5, 2)
    np.testing.assert_allclose(t.phi @ t.psi.T, m, atol=1e-5)  # rank-2 matrix: exact
    q = np.stack([V_TABLE, 1.0 - V_TABLE, 0.5 * V_TABLE], axis=2)  # (G, S, A)
    mq = q.transpose(1, 2, 0).reshape(6 * A, 5)  # row s * A + a
    tq = factor_targets(mq, 3, n_actions=A)
    assert tq.phi.shape == (6, A, 3)
    np.testing.assert_allclose(np.einsum("san,gn->gsa", tq.phi, tq.psi), q, atol=1e-5)
    with pytest.raises(ValueError, match="S \\* A, G"):
        factor_targets(np.zeros((7, 5)), 2, n_actions=A)


@pytest.mark.slow  # trains to convergence or starts a process: the full tier only
def test_two_stage_reaches_targets_and_reproduces_matrix():
    # one-hot features: the networks can take any targets, so regression alone decides the fit
    x_s, x_g = np.eye(6, dtype=np.float32), np.eye(5, dtype=np.float32)
    m = V_TABLE.T
    t = factor_targets(m, 2)
    model = model_for(n_s=6, n_g=5)
    curve = train_two_stage(model, x_s, t.phi, x_g, t.psi, 1500, generator=gen(0), eval_every=500)
    with torch.no_grad():
        phi = model.embed_state(torch.as_tensor(x_s)).numpy()
        psi = model.embed_goal(torch.as_tensor(x_g)).numpy()
        table = model.table(torch.as_tensor(x_s), torch.as_tensor(x_g)).numpy()
    np.testing.assert_allclose(phi, t.phi, atol=0.03)
    np.testing.assert_allclose(psi, t.psi, atol=0.03)
    np.testing.assert_allclose(table.T, m, atol=0.03)
    assert set(curve.metrics) == {"phi_loss", "psi_loss"}
    np.testing.assert_allclose(curve.loss, curve.metrics["phi_loss"] + curve.metrics["psi_loss"])
    assert curve.loss[-1] < 1e-3


@pytest.mark.slow  # trains to convergence or starts a process: the full tier only
def test_two_stage_q_form():
    x_s, x_g = np.eye(6, dtype=np.float32), np.eye(5, dtype=np.float32)
    q = np.stack([V_TABLE, 1.0 - V_TABLE, 0.5 * V_TABLE], axis=2)  # (G, S, A)
    t = factor_targets(q.transpose(1, 2, 0).reshape(6 * A, 5), 3, n_actions=A)
    model = model_for(form="Q", n_s=6, n_g=5, rank=3)
    train_two_stage(model, x_s, t.phi, x_g, t.psi, 1500, generator=gen(0))
    with torch.no_grad():
        table = model.table(torch.as_tensor(x_s), torch.as_tensor(x_g)).numpy()  # (G, S, A)
    np.testing.assert_allclose(table, q, atol=0.05)


def test_two_stage_deterministic():
    t = factor_targets(V_TABLE.T, 2)
    params = []
    for _ in range(2):
        model = model_for()
        train_two_stage(model, X_S, t.phi, X_G, t.psi, 30, generator=gen(7))
        params.append([p.detach().clone() for p in model.parameters()])
    assert all(torch.equal(a, b) for a, b in zip(*params))


def test_fused_adam_is_the_per_parameter_loop_to_rounding():
    """fused_adam changes Adam's kernel, not its rule: 30 two-stage steps and 30 e2e steps land on the loop's weights
    to float rounding (not bit for bit), and a non-bool is refused."""
    t = factor_targets(V_TABLE.T, 2)
    data = data_from_table(V_TABLE, X_S, X_G)
    out = {}
    for fused in (False, True):
        a, b = model_for(), model_for()
        train_two_stage(a, X_S, t.phi, X_G, t.psi, 30, generator=gen(7), fused_adam=fused)
        train_e2e(b, data, 30, generator=gen(7), fused_adam=fused)
        out[fused] = [p.detach().clone() for p in (*a.parameters(), *b.parameters())]
    for loop, fused in zip(out[False], out[True]):
        torch.testing.assert_close(fused, loop, rtol=1e-4, atol=1e-6)
    with pytest.raises(ValueError, match="fused_adam must be true or false"):
        train_e2e(model_for(), data, 1, generator=gen(0), fused_adam=1)


@pytest.mark.parametrize("fused", [False, True])
def test_adam_is_torch_optim_adam_bit_for_bit(fused):
    """uvfa.learn.training.Adam (torch's functional Adam on state kept here) gives torch.optim.Adam's weights exactly,
    with a parameter whose grad is None on some steps (skipped, as torch skips it)."""
    weights = [torch.randn(5, 3, generator=gen(0)), torch.randn(3, generator=gen(1))]
    grads = [[torch.randn(5, 3, generator=gen(10 + k)), torch.randn(3, generator=gen(20 + k))] for k in range(25)]
    ours = [w.clone().requires_grad_() for w in weights]
    theirs = [w.clone().requires_grad_() for w in weights]
    a, b = training_module.adam(ours, 0.01, fused), torch.optim.Adam(theirs, lr=0.01, fused=fused)
    for k, (g0, g1) in enumerate(grads):
        for opt, ps in ((a, ours), (b, theirs)):
            opt.zero_grad(set_to_none=True)
            ps[0].grad = g0.clone()
            ps[1].grad = None if k % 3 == 1 else g1.clone()
            opt.step()
    assert all(torch.equal(x, y) for x, y in zip(ours, theirs))
    with pytest.raises(ValueError, match="fused_adam must be true or false"):
        training_module.adam(ours, 0.01, "yes")


def test_two_stage_partially_symmetric_trains_shared_layer():
    t = factor_targets(V_TABLE.T, 2)
    model = model_for(arch="partially_symmetric")
    shared_before = model.shared.weight.detach().clone()
    curve = train_two_stage(model, X_S, t.phi, X_G, t.psi, 300, generator=gen(0), eval_every=100)
    assert not torch.equal(model.shared.weight, shared_before)
    assert curve.loss[-1] < curve.loss[0]


def test_two_stage_refuses_what_it_cannot_train():
    t = factor_targets(V_TABLE.T, 2)
    with pytest.raises(ValueError, match="two-stream architecture"):
        train_two_stage(model_for(arch="concat", h=None), X_S, t.phi, X_G, t.psi, 5, generator=gen(0))
    with pytest.raises(ValueError, match="h='distance'"):
        train_two_stage(model_for(h="distance"), X_S, t.phi, X_G, t.psi, 5, generator=gen(0))
    # allowed when the caller vouches that the targets match h
    train_two_stage(model_for(h="distance"), X_S, t.phi, X_G, t.psi, 5, generator=gen(0), targets_match_h=True)
    with pytest.raises(ValueError, match="target_phi must be"):
        train_two_stage(model_for(), X_S, t.phi[:5], X_G, t.psi, 5, generator=gen(0))
    with pytest.raises(ValueError, match="target_psi must be"):
        train_two_stage(model_for(rank=3), X_S, np.zeros((6, 3)), X_G, t.psi, 5, generator=gen(0))
    with pytest.raises(ValueError, match="target_phi must be 3-D"):
        train_two_stage(model_for(form="Q"), X_S, t.phi, X_G, t.psi, 5, generator=gen(0))
    with pytest.raises(ValueError, match="target_psi has 1 NaN"):
        psi = t.psi.copy()
        psi[0, 0] = np.nan
        train_two_stage(model_for(), X_S, t.phi, X_G, psi, 5, generator=gen(0))


@pytest.mark.slow  # trains to convergence or starts a process: the full tier only
def test_fine_tune_after_two_stage_lowers_e2e_loss():
    assert fine_tune is train_e2e
    data = v_data()
    t = factor_targets(V_TABLE.T, 2)
    model = model_for()
    train_two_stage(model, X_S, t.phi, X_G, t.psi, 200, generator=gen(0))
    after_two_stage = mse(model, data)
    fine_tune(model, data, 400, generator=gen(1))
    after_fine_tune = mse(model, data)
    assert after_fine_tune < 0.5 * after_two_stage


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_runs_and_matches_shapes():
    data = v_data()
    model = model_for()
    curve = train_e2e(model, data, 20, generator=gen(0), device="cuda", eval_every=10)
    assert next(model.parameters()).device.type == "cuda"
    assert curve.step.tolist() == [10, 20]
    t = factor_targets(V_TABLE.T, 2)
    train_two_stage(model, X_S, t.phi, X_G, t.psi, 20, generator=gen(0))
    on_cuda = mse(model, data)
    assert np.isclose(on_cuda, mse(model.cpu(), data), rtol=1e-4, atol=1e-7)  # the same model scores the same on both


def test_one_function_draws_the_minibatches_of_both_paths():
    """draw_minibatch makes the calls the loops made (torch.randint, then the first k of torch.randperm), int64, in
    order; draw_minibatches (the compiled paths') is it update after update, leaving the generator where it is."""
    from uvfa.learn.training import Draw, draw_minibatch, draw_minibatches

    draws = (Draw(50, 4), Draw(9, 3, distinct=True))
    ahead, loop, by_hand = gen(5), gen(5), gen(5)
    rows, goals = draw_minibatches(ahead, 6, *draws)
    assert rows.dtype == goals.dtype == np.int64 and rows.shape == (6, 4) and goals.shape == (6, 3)
    for i in range(6):
        t, g = draw_minibatch(loop, *draws)
        assert t.dtype == g.dtype == torch.int64
        assert torch.equal(t, torch.randint(50, (4,), generator=by_hand))
        assert torch.equal(g, torch.randperm(9, generator=by_hand)[:3])
        np.testing.assert_array_equal(rows[i], t.numpy())
        np.testing.assert_array_equal(goals[i], g.numpy())
        assert len(set(goals[i].tolist())) == 3
    assert torch.equal(ahead.get_state(), loop.get_state()) and torch.equal(loop.get_state(), by_hand.get_state())
