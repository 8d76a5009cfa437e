"""uvfa.learn.kernels: the compiled learners (direct bootstrapping, the two-stage regression) make the autograd loops'
draws and updates, to float rounding, with autograd's gradient.

Slow tier: the first call of each kernel in a process compiles it (about 15 s for bootstrap_updates on a cold numba
cache; NUMBA_CACHE_DIR keeps it for the next process).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from uvfa.data.experience import random_walk
from uvfa.envs.gridworld import grid_mdp, load_layout
from uvfa.learn import kernels
from uvfa.learn.bootstrap import (
    BootstrapConfig,
    DivergenceError,
    held_out_pairs,
    one_hot_columns,
    train_bootstrap,
)
from uvfa.learn.training import CompiledState, train_two_stage
from uvfa.models.architectures import build_uvfa

pytestmark = pytest.mark.slow

A = 4


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def room():
    """(history, x (S, S) one-hot, goals (S,)): four-rooms, every state a goal, a random walk of 300 steps."""
    layout = load_layout("four_rooms", None)
    mdp = grid_mdp(layout, 0.9)
    hist = random_walk(mdp, layout, 300, 20, np.random.default_rng(0))
    n = mdp.n_states
    return hist, np.eye(n, dtype=np.float32), np.arange(n)


HIST, X, GOALS = room()
N = len(GOALS)


def q_model(h="distance", arch="two_stream", form="Q", seed=0):
    return build_uvfa(arch, form, h, N, N, A, 3, hidden=16, gamma=0.9, generator=gen(seed))


def run_bootstrap(compiled: bool, h="distance", steps=40, goal_batch=7, lr=0.01, seed=0, **kw):
    model = q_model(h, seed=seed)
    held = held_out_pairs(N, N, 0.3, gen(9))
    cfg = BootstrapConfig(steps=steps, batch_size=5, goal_batch=goal_batch, lr=lr, compiled=compiled, **kw)
    curve = train_bootstrap(model, HIST, X, X, GOALS, cfg, generator=gen(seed), held_out=held, eval_every=10)
    return model, curve


# --- direct bootstrapping ------------------------------------------------------------------------


@pytest.mark.parametrize("h", ["distance", "dot"])
@pytest.mark.parametrize("goal_batch", [7, 1000])
def test_bootstrap_kernel_is_the_autograd_loop_to_rounding(h, goal_batch):
    """The same draws, held-out pairs, targets and Adam: after 40 updates (lr 0.01) the weights and the curve agree.
    Adam's step is about lr x sign(gradient), so a weight whose gradient is near 0 can move by a rounding's sign:
    the tolerance is lr / 100, far below what a wrong gradient or draw moves (of order lr per update)."""
    (loop, c_loop), (comp, c_comp) = (run_bootstrap(c, h, goal_batch=goal_batch) for c in (False, True))
    for a, b in zip(loop.parameters(), comp.parameters()):
        torch.testing.assert_close(b, a, rtol=1e-3, atol=1e-4)
    np.testing.assert_allclose(c_comp.loss, c_loop.loss, rtol=1e-4)
    np.testing.assert_allclose(c_comp.metrics["kept"], c_loop.metrics["kept"], rtol=1e-12)
    np.testing.assert_array_equal(c_comp.step, c_loop.step)


def loop_gradient(model, t, g, held):
    """The loop's loss of one goal-table update (targets from the model, no gradient), backpropagated by autograd."""
    x = torch.from_numpy(X)
    s, a, s2 = (torch.as_tensor(v[t]) for v in (HIST.state, HIST.action, HIST.next_state))
    goal = torch.as_tensor(GOALS)[g][:, None]  # (k, 1)
    with torch.no_grad():
        q_next = model.table(x[s2], x[g]).amax(2)  # (k, B)
        hit = s2[None, :] == goal
        reward = (hit & (torch.as_tensor(HIST.state_discount[t]) != 0)[None, :]).float()
        discount = torch.where(hit, 0.0, torch.as_tensor(HIST.discount[t]).float()[None, :])
        y = reward + discount * q_next
    q = model.table(x[s], x[g]).gather(2, a[None, :, None].expand(len(g), len(t), 1)).squeeze(2)
    keep = (~held[s][:, g].T).float()
    loss = (keep * (q - y) ** 2).sum() / keep.sum()
    model.zero_grad()
    loss.backward()
    return float(loss.detach()), [p.grad.clone() for p in model.parameters()]


@pytest.mark.parametrize("h", ["distance", "dot"])
@pytest.mark.parametrize("hot", [True, False])
def test_bootstrap_kernel_gradient_is_autograds(h, hot):
    """One update of the kernel, from the model's weights: its loss and the gradient it leaves in CompiledState.grad
    are autograd's of the loop's loss, with the one-hot inputs gathered (hot) or multiplied in full."""
    model = q_model(h, seed=3)
    held = held_out_pairs(N, N, 0.3, gen(9))
    t, g = np.array([0, 5, 17, 17, 40]), np.array([3, 0, 11, 7, 2])
    loss, grads = loop_gradient(model, torch.as_tensor(t), torch.as_tensor(g), held)
    state = CompiledState(model)
    ints = (
        np.ascontiguousarray(v, dtype=np.int64)
        for v in (GOALS, HIST.state, HIST.action, HIST.next_state, HIST.next_state)
    )
    floats = (np.ascontiguousarray(v, dtype=np.float64) for v in (HIST.state_discount, HIST.discount))
    cols = one_hot_columns(X) if hot else np.empty(0, dtype=np.int64)
    assert len(cols) == (N if hot else 0)
    arrays = (X, X, cols, cols, *ints, *floats, held.numpy())
    out_loss, kept = np.empty(1), np.empty(1)
    log_gamma = np.float32(np.log(0.9) if h == "distance" else 0.0)
    i, code = kernels.bootstrap_updates(
        *state.kernel_args(), 1e-3, h == "distance", log_gamma, *arrays, t[None], g[None], 50, 0, 1, out_loss, kept
    )
    assert (i, code) == (-1, 0)
    assert out_loss[0] == pytest.approx(loss, rel=1e-5)
    for ours, theirs in zip([*state.phi_g, *state.psi_g], grads):
        torch.testing.assert_close(torch.from_numpy(ours), theirs, rtol=1e-4, atol=1e-7)


def test_bootstrap_kernel_is_deterministic():
    a, b = run_bootstrap(True, seed=4)[0], run_bootstrap(True, seed=4)[0]
    c = run_bootstrap(True, seed=5)[0]
    assert all(np.array_equal(p.detach().numpy(), q.detach().numpy()) for p, q in zip(a.parameters(), b.parameters()))
    assert any(not torch.equal(p, q) for p, q in zip(a.parameters(), c.parameters()))


def test_bootstrap_kernel_reports_divergence_as_the_loop_does():
    """A huge learning rate diverges at the same update in both, with the same loss history length; a planted
    infinite one is reported at update 1 as a non-finite parameter when parameters are checked every update."""
    steps = {}
    for compiled in (False, True):
        with pytest.raises(DivergenceError) as info:
            run_bootstrap(compiled, "dot", steps=200, lr=1e30)
        steps[compiled] = (info.value.step, len(info.value.loss_history), "TD loss" in str(info.value))
    assert steps[True] == steps[False]
    cfg = BootstrapConfig(steps=20, batch_size=5, goal_batch=7, compiled=True, check_every=1)
    object.__setattr__(cfg, "lr", float("inf"))
    with pytest.raises(DivergenceError, match="diverged at step 1: a parameter became non-finite") as info:
        train_bootstrap(q_model(), HIST, X, X, GOALS, cfg, generator=gen(0))
    assert len(info.value.loss_history) == 1 and np.isfinite(info.value.loss_history[0])


def test_bootstrap_kernel_eval_fn_sees_the_current_weights():
    seen = []
    model = q_model()
    cfg = BootstrapConfig(steps=20, batch_size=5, goal_batch=7, compiled=True)
    train_bootstrap(
        model,
        HIST,
        X,
        X,
        GOALS,
        cfg,
        generator=gen(0),
        eval_every=10,
        eval_fn=lambda m: seen.append(m.psi[0].weight.detach().clone()) or 0.0,
    )
    assert len(seen) == 2 and not torch.equal(seen[0], seen[1])
    assert torch.equal(seen[1], model.psi[0].weight.detach())


@pytest.mark.parametrize(
    "model,change,match",
    [
        (lambda: q_model(arch="partially_symmetric"), {}, "covers a two_stream Q-form"),
        (lambda: q_model(form="V"), {}, "a V-form model needs next_state_table"),
        (lambda: q_model(), {"goal_batch": 0}, "covers goal_batch >= 1"),
        (lambda: q_model(), {"target_update_every": 5}, "target_update_every 0"),
        (lambda: q_model().double(), {}, "runs on the CPU in float32"),
    ],
)
def test_bootstrap_kernel_refuses_what_it_does_not_cover(model, change, match):
    cfg = BootstrapConfig(**{"steps": 2, "batch_size": 5, "goal_batch": 7, "compiled": True, **change})
    with pytest.raises(ValueError, match=match):
        train_bootstrap(model(), HIST, X, X, GOALS, cfg, generator=gen(0))


def test_one_hot_columns():
    np.testing.assert_array_equal(one_hot_columns(np.eye(3)[[2, 0, 0]]), [2, 0, 0])
    for dense in (np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[0.5, 0.0]]), np.zeros((2, 2)), np.zeros((0, 2))):
        assert one_hot_columns(dense).shape == (0,)


def test_compiled_flag_is_validated():
    with pytest.raises(ValueError, match="^compiled must be true or false"):
        BootstrapConfig(steps=1, compiled=1)


# --- two-stage regression ------------------------------------------------------------------------

RNG = np.random.default_rng(3)
X_S, X_G = RNG.random((7, 9)).astype(np.float32), RNG.random((5, 2)).astype(np.float32)


def targets(form):
    t_phi = RNG.standard_normal((7, 2) if form == "V" else (7, A, 2)).astype(np.float32)
    return t_phi, RNG.standard_normal((5, 2)).astype(np.float32)


def regress_model(form="V", arch="two_stream"):
    return build_uvfa(arch, form, "dot", 9, 2, A, 2, hidden=16, generator=gen(0))


@pytest.mark.parametrize("form", ["V", "Q"])
def test_regress_kernel_is_the_autograd_loop_to_rounding(form):
    """The same draws and updates as the autograd loop (per-parameter Adam): after 40 steps the weights and the
    curve agree to float rounding."""
    t_phi, t_psi = targets(form)
    out = {}
    for compiled in (False, True):
        model = regress_model(form)
        curve = train_two_stage(model, X_S, t_phi, X_G, t_psi, 40, generator=gen(5), eval_every=10, compiled=compiled)
        out[compiled] = model, curve
    (loop, c_loop), (comp, c_comp) = out[False], out[True]
    for a, b in zip(loop.parameters(), comp.parameters()):
        torch.testing.assert_close(b, a, rtol=1e-4, atol=1e-6)
    for name in ("phi_loss", "psi_loss"):
        np.testing.assert_allclose(c_comp.metrics[name], c_loop.metrics[name], rtol=1e-4)
    np.testing.assert_array_equal(c_comp.step, c_loop.step)


def test_regress_kernel_gradient_is_autograds():
    """One step of regress_updates leaves autograd's gradient of MSE(phi) + MSE(psi) in CompiledState.grad, and the
    per-stream sums of squared errors."""
    model = regress_model("Q")
    t_phi, t_psi = targets("Q")
    rows, cols = np.array([[0, 3, 3, 6]]), np.array([[4, 1, 0, 0]])
    x_s, x_g = torch.from_numpy(X_S[rows[0]]), torch.from_numpy(X_G[cols[0]])
    y_s, y_g = torch.from_numpy(t_phi[rows[0]].reshape(4, -1)), torch.from_numpy(t_psi[cols[0]])
    (torch.mean((model.phi(x_s) - y_s) ** 2) + torch.mean((model.psi(x_g) - y_g) ** 2)).backward()
    with torch.no_grad():
        expected = [float(((model.phi(x_s) - y_s) ** 2).sum()), float(((model.psi(x_g) - y_g) ** 2).sum())]
    state = CompiledState(model)
    sse = np.empty((1, 2))
    kernels.regress_updates(*state.kernel_args(), 1e-3, X_S, t_phi.reshape(7, -1), X_G, t_psi, rows, cols, sse)
    np.testing.assert_allclose(sse[0], expected, rtol=1e-5)
    for ours, p in zip([*state.phi_g, *state.psi_g], model.parameters()):
        torch.testing.assert_close(torch.from_numpy(ours), p.grad, rtol=1e-4, atol=1e-7)


def test_regress_kernel_refusals_and_eval_fn():
    t_phi, t_psi = targets("V")
    with pytest.raises(ValueError, match="compiled=True needs the two_stream architecture"):
        model = build_uvfa("partially_symmetric", "V", "dot", 2, 2, A, 2, hidden=16, generator=gen(0))
        train_two_stage(model, X_S[:, :2], t_phi, X_G, t_psi, 5, generator=gen(0), compiled=True)
    with pytest.raises(ValueError, match="compiled must be true or false"):
        train_two_stage(regress_model(), X_S, t_phi, X_G, t_psi, 5, generator=gen(0), compiled="yes")
    with pytest.raises(ValueError, match="runs on the CPU in float32"):
        train_two_stage(regress_model().double(), X_S, t_phi, X_G, t_psi, 5, generator=gen(0), compiled=True)
    seen = []
    model = regress_model()
    train_two_stage(
        model,
        X_S,
        t_phi,
        X_G,
        t_psi,
        20,
        generator=gen(0),
        eval_every=10,
        compiled=True,
        eval_fn=lambda m: seen.append(m.psi[0].weight.detach().clone()) or 0.0,
    )
    assert len(seen) == 2 and not torch.equal(seen[0], seen[1])
    assert torch.equal(seen[1], model.psi[0].weight.detach())
