"""numba kernels of the small-network learners: an update costs its arithmetic, not torch's per-op dispatch.

On networks of this size (two hidden layers of 128, minibatches of 16-20) a torch update is ~60 small ops, and their
dispatch, not the arithmetic, is most of its time. Each kernel here does a learner's whole update loop in one
compiled call: the forward pass of the MLPs (uvfa.models.networks.MLP: Linear, ReLU, Linear, ReLU, Linear), the
loss, its gradient written out (back through the output, then each layer), and Adam, on float32 numpy views of the
model's parameters.

    bootstrap_updates   direct bootstrapping, Equation 1 (uvfa.learn.bootstrap, BootstrapConfig.compiled)
    regress_updates     the two-stage regression, Algorithm 1 lines 20-23 (uvfa.learn.training.train_two_stage,
                        compiled=True)

This docstring is the one place that says what the compiled learners cover, in which order they draw, and how
they match their autograd loops; the learners, the configs and docs/design.md refer here.

What each kernel covers (the learner refuses compiled = True for anything else, with a ValueError naming the
setting; stages/bootstrap.py, stages/regress.py and the fig11_bootstrap experiment check their own params first):

    bootstrap_updates   train_bootstrap of a ``two_stream`` Q-form UVFA, h distance or dot, over a goal table
                        (goal_batch >= 1) with targets from the model itself (target_update_every 0) and a constant
                        learning rate (lr_final or lr_decay_from 1); held-out pairs, check_every and eval_at as the
                        loop has them; fused_adam and reuse_psi do not apply.
    regress_updates     train_two_stage of a ``two_stream`` model (separate phi and psi), V or Q form, h dot (or
                        distance with targets_match_h); stop_fn and eval_fn as the loop has them; fused_adam does
                        not apply.

Both need phi and psi as uvfa.models.networks.MLP (Linear, ReLU, Linear, ReLU, Linear) on the CPU in float32
(uvfa.learn.training.CompiledState); a one-hot input layer is a gather (uvfa.learn.bootstrap.one_hot_columns), other
inputs are multiplied in full.

The draws. Both paths of a learner take every index from uvfa.learn.training.draw_minibatch, from the same seeded
torch.Generator and in the same order: the autograd loop once per update, the compiled path the stretch of updates
up to the next curve point before each kernel call (draw_minibatches), so that at every curve point the generator
stands where the loop's does. Per update, in order:

    bootstrap_updates   B transitions, torch.randint(T, (B,)); then k = min(goal_batch, G) distinct goals,
                        torch.randperm(G)[:k] (the loop with goal_batch 0 draws B goals, torch.randint(G, (B,)))
    regress_updates     B state rows, torch.randint(S_obs, (B,)) (line 20); then B goal rows,
                        torch.randint(G_obs, (B,)) (line 22)

(train_e2e and uvfa.learn.neural_horde draw their B entries or transitions there too, torch.randint(N, (B,)).)

With the same draws, held-out pairs, targets, loss and Adam rule, a kernel's result equals its autograd loop's to
float rounding, not bit for bit: its sums and Adam's moments are computed in its own order, torch's in another
(tests/test_compiled.py: weights and curve after 40 updates, one update's loss and gradient against autograd's,
divergence reported at the loop's update, every setting refused). Over 10^4 updates the rounding differences grow until the two are different samples of the same training.

Compiled with ``cache=True`` (kept on disk under NUMBA_CACHE_DIR, by module name: uvfa.core.jit_cache; a process
pays the compile, about 15 s for bootstrap_updates, once per machine and source) and without fast-math (IEEE order:
no reassociation, no fused multiply-add), so the arithmetic is what the source says on every CPU. The matrix
products go to the BLAS numba links (scipy's OpenBLAS, pinned to one kernel path by stages/_common.py). Adam is
torch.optim.Adam's rule (betas 0.9, 0.999, eps 1e-8, bias-corrected; supplement B) in a loop of its own.
"""

from __future__ import annotations

import numba
import numpy as np

from uvfa.core import jit_cache  # noqa: F401  (numba's cache locator, named by NUMBA_CACHE_LOCATOR_CLASSES)

__all__ = ["bootstrap_updates", "regress_updates"]

#: error_model "numpy": IEEE division (x / 0 is inf or nan, not a ZeroDivisionError), which lets LLVM vectorise the loops
_jit = numba.njit(cache=True, nogil=True, error_model="numpy")
# ---------------------------------------------------------------------------------------------


@_jit
def _linear(x, w, b, relu, out):
    """out = x @ w.T + b (w (O, I), as nn.Linear holds it), ReLU'd when ``relu``: one layer of uvfa.models.networks.MLP."""
    np.dot(x, w.T, out)
    for r in range(out.shape[0]):
        for o in range(out.shape[1]):
            v = out[r, o] + b[o]
            out[r, o] = v if (v > 0.0 or not relu) else 0.0


@_jit
def _first_layer(x, hot, w, b, out):
    """An MLP's first layer and ReLU, _linear(x, w, b, True, out); or, when ``hot`` (R,) gives each row's one-hot
    column (x[r] = e_{hot[r]}), the same values by a gather: x[r] @ w.T is w[:, hot[r]] exactly (the other products
    are zeros)."""
    if hot.shape[0] == 0:
        _linear(x, w, b, True, out)
        return
    for r in range(out.shape[0]):
        c = hot[r]
        for o in range(out.shape[1]):
            v = w[o, c] + b[o]
            out[r, o] = v if v > 0.0 else 0.0


@_jit
def _mlp_backward(d_out, x, hot, h1, h2, w2, w3, grads, d2, d1):
    """The gradient of an MLP's three layers (written into ``grads``, its 6 arrays) from d loss / d output
    ``d_out`` (R, O) of a forward pass on inputs x (R, I) (one-hot at columns ``hot`` (R,), or dense when ``hot`` is
    empty) with ReLU outputs h1, h2 (R, H); d2, d1 (R, H) scratch."""
    g1, gb1, g2, gb2, g3, gb3 = grads
    np.dot(d_out.T, h2, g3)
    np.dot(d_out, w3, d2)
    for r in range(d2.shape[0]):
        for o in range(d2.shape[1]):
            if h2[r, o] <= 0.0:  # ReLU's gradient: 0 where the unit is off (torch's threshold_backward)
                d2[r, o] = 0.0
    np.dot(d2.T, h1, g2)
    np.dot(d2, w2, d1)
    for r in range(d1.shape[0]):
        for o in range(d1.shape[1]):
            if h1[r, o] <= 0.0:
                d1[r, o] = 0.0
    if hot.shape[0] == 0:
        np.dot(d1.T, x, g1)
    else:  # x one-hot: d1.T @ x adds row r of d1 into column hot[r]
        g1[:] = 0.0
        for r in range(d1.shape[0]):
            c = hot[r]
            for o in range(d1.shape[1]):
                g1[o, c] += d1[r, o]
    gb3[:] = 0.0
    gb2[:] = 0.0
    gb1[:] = 0.0
    for r in range(d_out.shape[0]):
        for o in range(gb3.shape[0]):
            gb3[o] += d_out[r, o]
        for o in range(gb2.shape[0]):
            gb2[o] += d2[r, o]
        for o in range(gb1.shape[0]):
            gb1[o] += d1[r, o]


@_jit
def _against_goals(e, eg_t, distance, acc):
    """acc[k] = ||e - psi_k||^2 (``distance``) or e . psi_k for one embedding e (n,) against every goal's, eg_t (n, K)
    (transposed, so the loop over goals runs innermost and vectorises; each sum still adds j = 0 .. n-1 in order)."""
    acc[:] = 0.0
    for j in range(e.shape[0]):
        u = e[j]
        for kk in range(acc.shape[0]):
            if distance:
                diff = u - eg_t[j, kk]
                acc[kk] += diff * diff
            else:
                acc[kk] += u * eg_t[j, kk]


@_jit
def _adam(flat, grad, m1, m2, adam_t, lr):
    """One Adam step of every parameter (flat), from its gradient (grad), moments m1, m2 and step count adam_t (1,):
    torch.optim.Adam's rule with betas 0.9, 0.999, eps 1e-8, bias-corrected (supplement B)."""
    f32 = np.float32
    adam_t[0] += 1
    step_size = f32(lr / (1.0 - 0.9 ** adam_t[0]))
    bc2_sqrt = f32(np.sqrt(1.0 - 0.999 ** adam_t[0]))
    for p in range(flat.shape[0]):
        gp = grad[p]
        m1[p] += f32(0.1) * (gp - m1[p])
        m2[p] = f32(0.999) * m2[p] + f32(0.001) * gp * gp
        flat[p] -= step_size * m1[p] / (np.sqrt(m2[p]) / bc2_sqrt + f32(1e-8))


@_jit
def _finite(flat):
    """True iff every entry of flat is finite (one sum decides the usual case, as uvfa.learn.td.params_finite)."""
    total = 0.0
    for p in range(flat.shape[0]):
        total += flat[p]
    if np.isfinite(total):
        return True
    for p in range(flat.shape[0]):
        if not np.isfinite(flat[p]):
            return False
    return True


@_jit
def bootstrap_updates(
    phi,
    psi,
    phi_g,
    psi_g,
    flat,
    grad,
    m1,
    m2,
    adam_t,
    lr,
    distance,
    log_gamma,
    x_states,
    x_goals,
    hot_s,
    hot_g,
    goal_states,
    state,
    action,
    next_state,
    next_goal,
    state_discount,
    discount,
    held_out,
    t_draws,
    g_draws,
    check_every,
    step0,
    last_step,
    loss_out,
    kept_out,
):
    """Updates step0 + 1 ... step0 + len(t_draws) of uvfa.learn.bootstrap.train_bootstrap (the settings the module
    doc lists) for draws t_draws (c, B) of transitions and g_draws (c, k) of goals, in place on the
    parameters (phi, psi: an MLP's 6 arrays each, views of ``flat``; phi_g, psi_g: their gradients, views of
    ``grad``) and Adam's moments m1, m2 and step count adam_t (1,). ``distance``: h = gamma^||a - b|| with
    log_gamma = log(gamma) (float32), else h = a . b. next_goal (T,): achieved(s_{t+1}) (next_state where goals are
    states), compared with the goal. Writes each update's loss (the mean over kept pairs) and kept
    fraction into loss_out, kept_out (c,); returns (i, code): the first update i whose loss (code 1) or, at a
    check (every check_every-th update and the last, last_step), parameters (code 2) are not finite, else (-1, 0).
    """
    w1, b1, w2, b2, w3, b3 = phi
    v1, c1, v2, c2, v3, c3 = psi
    n_b, n_k = t_draws.shape[1], g_draws.shape[1]
    n_hid, n_rank = w1.shape[0], v3.shape[0]
    n_a = w3.shape[0] // n_rank
    f32 = np.float32
    tiny = f32(np.finfo(np.float32).tiny)
    # phi's forward pass on s_t (trained, kept for the backward pass) and on s_{t+1} (targets); psi's on the k goals
    xt = np.empty((n_b, x_states.shape[1]), dtype=f32)
    xn = np.empty((n_b, x_states.shape[1]), dtype=f32)
    xg = np.empty((n_k, x_goals.shape[1]), dtype=f32)
    h1t, h2t = np.empty((n_b, n_hid), dtype=f32), np.empty((n_b, n_hid), dtype=f32)
    h1n, h2n = np.empty((n_b, n_hid), dtype=f32), np.empty((n_b, n_hid), dtype=f32)
    et, en = np.empty((n_b, n_a * n_rank), dtype=f32), np.empty((n_b, n_a * n_rank), dtype=f32)
    k1, k2 = np.empty((n_k, n_hid), dtype=f32), np.empty((n_k, n_hid), dtype=f32)
    eg = np.empty((n_k, n_rank), dtype=f32)
    eg_t = np.empty((n_rank, n_k), dtype=f32)  # psi transposed: loops over goals run innermost, vectorised
    acc, best = np.empty(n_k, dtype=f32), np.empty(n_k, dtype=f32)
    y, coef = np.empty((n_b, n_k), dtype=f32), np.empty((n_b, n_k), dtype=f32)
    d_es = np.zeros((n_b, n_a * n_rank), dtype=f32)  # d loss / d phi(s_t): nonzero only at a_t's n columns
    d_eg_t = np.empty((n_rank, n_k), dtype=f32)  # d loss / d psi(g), transposed
    scratch_t = (np.empty((n_b, n_hid), dtype=f32), np.empty((n_b, n_hid), dtype=f32))
    scratch_g = (np.empty((n_k, n_hid), dtype=f32), np.empty((n_k, n_hid), dtype=f32))
    # one-hot inputs (hot_s (S,), hot_g (G,) their columns; empty: dense): the rows' columns, for _first_layer
    ht = np.empty(n_b if hot_s.shape[0] else 0, dtype=np.int64)
    hn = np.empty(n_b if hot_s.shape[0] else 0, dtype=np.int64)
    hg = np.empty(n_k if hot_g.shape[0] else 0, dtype=np.int64)
    for i in range(t_draws.shape[0]):
        for b in range(n_b):
            xt[b] = x_states[state[t_draws[i, b]]]
            xn[b] = x_states[next_state[t_draws[i, b]]]
            if ht.shape[0]:
                ht[b] = hot_s[state[t_draws[i, b]]]
                hn[b] = hot_s[next_state[t_draws[i, b]]]
        for kk in range(n_k):
            xg[kk] = x_goals[g_draws[i, kk]]
            if hg.shape[0]:
                hg[kk] = hot_g[g_draws[i, kk]]
        _first_layer(xt, ht, w1, b1, h1t)
        _linear(h1t, w2, b2, True, h2t)
        _linear(h2t, w3, b3, False, et)  # (B, A n): row b's phi(s, a) at columns a n ... (a + 1) n - 1
        _first_layer(xn, hn, w1, b1, h1n)
        _linear(h1n, w2, b2, True, h2n)
        _linear(h2n, w3, b3, False, en)
        _first_layer(xg, hg, v1, c1, k1)
        _linear(k1, v2, c2, True, k2)
        _linear(k2, v3, c3, False, eg)
        eg_t[:] = eg.T
        # targets y = r_g + gamma_g(s_{t+1}) max_a' h(phi(s_{t+1}, a'), psi(g)), no gradient (Equation 1). For the
        # distance h, max_a' gamma^d_a' = gamma^(min_a' d_a'): one exp per pair
        for b in range(n_b):
            t = t_draws[i, b]
            for a2 in range(n_a):
                _against_goals(en[b, a2 * n_rank : (a2 + 1) * n_rank], eg_t, distance, acc)
                for kk in range(n_k):
                    if a2 == 0:
                        best[kk] = acc[kk]
                    elif distance:
                        best[kk] = min(best[kk], acc[kk])
                    else:
                        best[kk] = max(best[kk], acc[kk])
            for kk in range(n_k):
                v = max(np.exp(np.sqrt(best[kk]) * log_gamma), tiny) if distance else best[kk]
                # section 4: R_g = 1 on entering g (next_goal: achieved(s_{t+1})), gamma_g(g) = 0
                if next_goal[t] == goal_states[g_draws[i, kk]]:
                    y[b, kk] = 1.0 if state_discount[t] != 0 else 0.0
                else:
                    y[b, kk] = f32(discount[t]) * v
        # the trained values h(phi(s_t, a_t), psi(g)); the loss over kept pairs; coef = d loss / d h, times
        # d h / d ||diff|| / ||diff|| for the distance h (so that d loss / d diff = coef diff)
        n_keep = 0
        for b in range(n_b):
            for kk in range(n_k):
                if not held_out[state[t_draws[i, b]], g_draws[i, kk]]:
                    n_keep += 1
        denom = f32(max(n_keep, 1))
        loss = 0.0
        for b in range(n_b):
            t = t_draws[i, b]
            col = action[t] * n_rank
            _against_goals(et[b, col : col + n_rank], eg_t, distance, acc)
            for kk in range(n_k):
                if held_out[state[t], g_draws[i, kk]]:
                    coef[b, kk] = 0.0  # a held-out pair: dropped from the loss
                    continue
                if distance:
                    dist = np.sqrt(acc[kk])
                    raw = np.exp(dist * log_gamma)
                    q = max(raw, tiny)
                    delta = q - y[b, kk]
                    # d gamma^||diff|| / d diff = q log(gamma) diff / ||diff||: 0 at diff = 0 (torch's subgradient)
                    # and where the clamp at tiny holds
                    grad_ok = dist > 0.0 and raw >= tiny
                    coef[b, kk] = f32(2.0) * delta / denom * q * log_gamma / dist if grad_ok else 0.0
                else:
                    delta = acc[kk] - y[b, kk]
                    coef[b, kk] = f32(2.0) * delta / denom
                loss += delta * delta
        loss_out[i] = loss / denom
        kept_out[i] = n_keep / (n_k * n_b)
        if not np.isfinite(loss_out[i]):
            return i, 1
        if n_keep == 0:
            continue  # no kept pair: no optimiser step (the loop's rule)
        # back through h into d loss / d phi(s_t, a_t) and d loss / d psi(g)
        d_es[:] = 0.0
        d_eg_t[:] = 0.0
        for b in range(n_b):
            col = action[t_draws[i, b]] * n_rank
            for j in range(n_rank):
                u = et[b, col + j]
                total = f32(0.0)
                for kk in range(n_k):
                    if distance:
                        term = coef[b, kk] * (u - eg_t[j, kk])
                        total += term
                        d_eg_t[j, kk] -= term
                    else:
                        total += coef[b, kk] * eg_t[j, kk]
                        d_eg_t[j, kk] += coef[b, kk] * u
                d_es[b, col + j] = total
        _mlp_backward(d_es, xt, ht, h1t, h2t, w2, w3, phi_g, scratch_t[0], scratch_t[1])
        _mlp_backward(d_eg_t.T, xg, hg, k1, k2, v2, v3, psi_g, scratch_g[0], scratch_g[1])
        _adam(flat, grad, m1, m2, adam_t, lr)
        step = step0 + i + 1
        if (step % check_every == 0 or step == last_step) and not _finite(flat):
            return i, 2
    return -1, 0


@_jit
def regress_updates(phi, psi, phi_g, psi_g, flat, grad, m1, m2, adam_t, lr, x_s, t_phi, x_g, t_psi, rows, cols, sse):
    """Updates of the two-stage regression (Algorithm 1, lines 20-23) for draws rows, cols (c, B): phi regressed on
    state rows x_s[rows] toward t_phi[rows] (t_phi (S_obs, O_phi): a row's A heads side by side for Q) and psi on
    goal rows x_g[cols] toward t_psi[cols] (G_obs, n), the loss MSE(phi) + MSE(psi), one Adam step over both, in
    place on the parameters (phi, psi, phi_g, psi_g, flat, grad as in bootstrap_updates). Writes each update's sum of
    squared errors per stream into sse (c, 2)."""
    f32 = np.float32
    n_b = rows.shape[1]
    n_hid = phi[0].shape[0]
    xs = np.empty((n_b, x_s.shape[1]), dtype=f32)
    xg = np.empty((n_b, x_g.shape[1]), dtype=f32)
    h1s, h2s = np.empty((n_b, n_hid), dtype=f32), np.empty((n_b, n_hid), dtype=f32)
    h1g, h2g = np.empty((n_b, n_hid), dtype=f32), np.empty((n_b, n_hid), dtype=f32)
    es, eg = np.empty((n_b, t_phi.shape[1]), dtype=f32), np.empty((n_b, t_psi.shape[1]), dtype=f32)
    scratch = (np.empty((n_b, n_hid), dtype=f32), np.empty((n_b, n_hid), dtype=f32))
    dense = np.empty(0, dtype=np.int64)  # the inputs are used as they are (no one-hot gather)
    scale_phi = f32(2.0 / (n_b * t_phi.shape[1]))  # d MSE / d error = 2 error / entries
    scale_psi = f32(2.0 / (n_b * t_psi.shape[1]))
    for i in range(rows.shape[0]):
        for b in range(n_b):
            xs[b] = x_s[rows[i, b]]  # line 20
            xg[b] = x_g[cols[i, b]]  # line 22
        _linear(xs, phi[0], phi[1], True, h1s)
        _linear(h1s, phi[2], phi[3], True, h2s)
        _linear(h2s, phi[4], phi[5], False, es)
        _linear(xg, psi[0], psi[1], True, h1g)
        _linear(h1g, psi[2], psi[3], True, h2g)
        _linear(h2g, psi[4], psi[5], False, eg)
        sse_phi, sse_psi = 0.0, 0.0
        for b in range(n_b):
            for o in range(es.shape[1]):
                err = es[b, o] - t_phi[rows[i, b], o]  # line 21
                sse_phi += err * err
                es[b, o] = err * scale_phi
            for o in range(eg.shape[1]):
                err = eg[b, o] - t_psi[cols[i, b], o]  # line 23
                sse_psi += err * err
                eg[b, o] = err * scale_psi
        sse[i, 0], sse[i, 1] = sse_phi, sse_psi
        _mlp_backward(es, xs, dense, h1s, h2s, phi[2], phi[4], phi_g, scratch[0], scratch[1])
        _mlp_backward(eg, xg, dense, h1g, h2g, psi[2], psi[4], psi_g, scratch[0], scratch[1])
        _adam(flat, grad, m1, m2, adam_t, lr)
