"""Matrix completion: OptSpace, masked SGD (dot and distance forms), zero-filled SVD, the dispatcher."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.spatial.distance import cdist

from uvfa.core.completion import (
    DistanceFactors,
    _gradient,
    _incoherence,
    _incoherence_grad,
    _objective,
    _Observed,
    _trim,
    als,
    complete,
    heldout_rmse,
    masked_sgd,
    optimal_s,
    optspace,
    svd_zero_fill,
)
from uvfa.core.factorise import Factors, svd_factorise


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Tiny full-batch tensors: one thread is ~10x faster than two on a busy 2-core machine (as stages/regress.py)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def low_rank(seed: int, rows: int = 60, cols: int = 40, rank: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(rows, rank)) @ rng.normal(size=(cols, rank)).T


def random_mask(seed: int, shape: tuple[int, int], fraction: float) -> np.ndarray:
    """Each entry observed with probability ``fraction``, redrawn until every row and column is observed."""
    rng = np.random.default_rng(seed)
    while True:
        mask = rng.random(shape) < fraction
        if mask.any(axis=0).all() and mask.any(axis=1).all():
            return mask


def relative_error(estimate: np.ndarray, truth: np.ndarray) -> float:
    return float(np.linalg.norm(estimate - truth) / np.linalg.norm(truth))


def sgd(matrix, mask, rank, seed=0, **options):
    return masked_sgd(matrix, mask, rank, generator=torch.Generator().manual_seed(seed), **options)


def with_missing(matrix: np.ndarray, mask: np.ndarray, fill: float) -> np.ndarray:
    out = matrix.copy()
    out[~mask] = fill
    return out


def distance_matrix(seed: int, rows: int = 40, cols: int = 30, rank: int = 3, gamma: float = 0.9) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return gamma ** cdist(2 * rng.normal(size=(rows, rank)), 2 * rng.normal(size=(cols, rank)))


# --------------------------------------------------------------------------- OptSpace


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_optspace_recovers_rank3_from_half_the_entries(seed):
    m = low_rank(seed)
    mask = random_mask(100 + seed, m.shape, 0.5)
    factors = optspace(m, mask, 3, np.random.default_rng(seed))
    assert isinstance(factors, Factors)
    assert factors.phi_hat.shape == (60, 3) and factors.psi_hat.shape == (40, 3)
    assert relative_error(factors.reconstruct(), m) < 1e-6
    # the zero-filled SVD is nowhere near
    assert relative_error(svd_zero_fill(m, mask, 3).reconstruct(), m) > 0.1


def test_optspace_fit_error_never_increases():
    m = low_rank(3)
    mask = random_mask(103, m.shape, 0.5)
    _, history = optspace(m, mask, 3, np.random.default_rng(0), return_history=True)
    assert history[-1] < 1e-10 < history[0]
    assert np.all(np.diff(history) <= 1e-12 * history[0])


def test_optspace_stops_at_tol_and_iterations():
    m = low_rank(4)
    mask = random_mask(104, m.shape, 0.5)
    _, loose = optspace(m, mask, 3, np.random.default_rng(0), tol=1e-3, return_history=True)
    assert loose[-1] < 1e-3 <= loose[-2]
    _, capped = optspace(m, mask, 3, np.random.default_rng(0), iterations=5, return_history=True)
    assert len(capped) == 6  # the initial fit error and one per iteration
    _, none = optspace(m, mask, 3, np.random.default_rng(0), iterations=0, return_history=True)
    assert len(none) == 1


def test_optspace_full_mask_exact_low_rank():
    m = low_rank(5, 20, 15, 2)
    factors = optspace(m, np.ones(m.shape, dtype=bool), 2, np.random.default_rng(0))
    assert relative_error(factors.reconstruct(), m) < 1e-10
    np.testing.assert_allclose(factors.singular_values, np.linalg.svd(m, compute_uv=False)[:2], rtol=1e-9)


def test_optspace_balanced_split_and_signs():
    m = low_rank(6)
    mask = random_mask(106, m.shape, 0.5)
    f = optspace(m, mask, 3, np.random.default_rng(0))
    sigma = np.linalg.svd(f.reconstruct(), compute_uv=False)[:3]
    np.testing.assert_allclose(f.singular_values, sigma, rtol=1e-10)
    assert np.all(np.diff(f.singular_values) <= 0)
    np.testing.assert_allclose(f.phi_hat.T @ f.phi_hat, np.diag(sigma), atol=1e-9 * sigma[0])
    np.testing.assert_allclose(f.psi_hat.T @ f.psi_hat, np.diag(sigma), atol=1e-9 * sigma[0])
    # the same factors as a truncated SVD of the reconstruction, signs included
    ref = svd_factorise(f.reconstruct(), 3)
    np.testing.assert_allclose(f.phi_hat, ref.phi_hat, atol=1e-8)
    np.testing.assert_allclose(f.psi_hat, ref.psi_hat, atol=1e-8)
    assert np.all(f.psi_hat[np.abs(f.psi_hat).argmax(axis=0), np.arange(3)] > 0)


def test_optspace_scale_equivariant():
    m = low_rank(7)
    mask = random_mask(107, m.shape, 0.5)
    a = optspace(m, mask, 3, np.random.default_rng(0), iterations=20).reconstruct()
    b = optspace(1000.0 * m, mask, 3, np.random.default_rng(0), iterations=20).reconstruct()
    np.testing.assert_allclose(b, 1000.0 * a, rtol=1e-8, atol=1e-8 * np.abs(b).max())


def test_optspace_all_zero_observations():
    mask = random_mask(0, (6, 5), 0.5)
    f = optspace(np.zeros((6, 5)), mask, 2, np.random.default_rng(0))
    np.testing.assert_array_equal(f.reconstruct(), np.zeros((6, 5)))


def test_optspace_incoherence_regulariser_runs():
    m = low_rank(8)
    mask = random_mask(108, m.shape, 0.5)
    # m0 = 1 makes G active for rows with ||x_i||^2 > 2 n (twice the average); the fit still improves
    f, history = optspace(m, mask, 3, np.random.default_rng(0), rho=1.0, m0=1.0, iterations=50, return_history=True)
    assert history[-1] < history[0]
    assert np.isfinite(f.reconstruct()).all()
    plain = optspace(m, mask, 3, np.random.default_rng(0), iterations=50)
    assert not np.allclose(f.reconstruct(), plain.reconstruct())  # the regulariser did act


def test_gradient_matches_reference_and_descends():
    rng = np.random.default_rng(1)
    m = rng.normal(size=(9, 7))
    mask = rng.random(m.shape) < 0.6
    rows, cols = np.nonzero(mask)
    obs = _Observed(m.shape, rows, cols, m[rows, cols])
    x = np.linalg.qr(rng.normal(size=(9, 2)))[0] * np.sqrt(9)  # x^T x = R I, as OptSpace starts
    y = np.linalg.qr(rng.normal(size=(7, 2)))[0] * np.sqrt(7)
    s = rng.normal(size=(2, 2))
    residual = obs.predict(x, s, y) - obs.values
    w, z = _gradient(obs, x, s, y, residual, 0.0, 1e4)
    # the reference code's dense formulas (gradF_t), transcribed
    e = mask.astype(float)
    m_e = np.where(mask, m, 0.0)
    xsy = x @ s @ y.T
    qx = x.T @ ((m_e - xsy) * e) @ (y @ s.T) / 9
    qy = y.T @ ((m_e - xsy) * e).T @ (x @ s) / 7
    np.testing.assert_allclose(w, ((xsy - m_e) * e) @ (y @ s.T) + x @ qx, atol=1e-12)
    np.testing.assert_allclose(z, ((xsy - m_e) * e).T @ (x @ s) + y @ qy, atol=1e-12)
    # tangent to the Grassmann manifold, and the directional derivative of F along (W, Z) is ||(W, Z)||^2
    np.testing.assert_allclose(x.T @ w, 0.0, atol=1e-10)
    np.testing.assert_allclose(y.T @ z, 0.0, atol=1e-10)
    h = 1e-6
    slope = (
        _objective(obs, x + h * w, s, y + h * z, 0.0, 1e4) - _objective(obs, x - h * w, s, y - h * z, 0.0, 1e4)
    ) / (2 * h)
    assert slope == pytest.approx(np.sum(w**2) + np.sum(z**2), rel=1e-6)


def test_incoherence_gradient_matches_finite_differences():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(6, 2)) * np.array([[1.0], [3.0], [0.5], [2.5], [1.0], [4.0]])
    m0 = 1.0
    assert _incoherence(x, m0) > 0
    grad = _incoherence_grad(x, m0)
    numeric = np.zeros_like(x)
    h = 1e-6
    for idx in np.ndindex(x.shape):
        step = np.zeros_like(x)
        step[idx] = h
        numeric[idx] = (_incoherence(x + step, m0) - _incoherence(x - step, m0)) / (2 * h)
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-8)


# --------------------------------------------------------------------------- the S step and trimming


def optimal_s_loop(x, y, m, mask):
    """The reference code's getoptS, with explicit loops: A[:, (i, j)] = vec(X^T ((x_i y_j^T) .* E) Y)."""
    n = x.shape[1]
    e = mask.astype(float)
    m_e = np.where(mask, m, 0.0)
    c = (x.T @ m_e @ y).flatten(order="F")
    a = np.empty((n * n, n * n))
    for i in range(n):
        for j in range(n):
            a[:, j * n + i] = (x.T @ (np.outer(x[:, i], y[:, j]) * e) @ y).flatten(order="F")
    return np.linalg.solve(a, c).reshape(n, n, order="F")


def optimal_s_entry_loop(x, y, m, mask):
    """The same least squares, one feature row per observed entry."""
    rows, features, targets = [], [], []
    for k in range(m.shape[0]):
        for g in range(m.shape[1]):
            if mask[k, g]:
                features.append([x[k, i] * y[g, j] for i in range(x.shape[1]) for j in range(y.shape[1])])
                targets.append(m[k, g])
                rows.append(k)
    sol, *_ = np.linalg.lstsq(np.array(features), np.array(targets), rcond=None)
    return sol.reshape(x.shape[1], y.shape[1])


def test_optimal_s_matches_loops():
    rng = np.random.default_rng(0)
    m = rng.normal(size=(7, 5))
    mask = rng.random((7, 5)) < 0.7
    x = rng.normal(size=(7, 2))
    y = rng.normal(size=(5, 2))
    rows, cols = np.nonzero(mask)
    s = optimal_s(x, y, rows, cols, m[rows, cols])
    assert s.shape == (2, 2)
    np.testing.assert_allclose(s, optimal_s_loop(x, y, m, mask), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(s, optimal_s_entry_loop(x, y, m, mask), rtol=1e-10, atol=1e-12)

    # and S is the least-squares optimum: perturbing it raises the observed error
    def loss(s_):
        return np.sum(((x @ s_ @ y.T - m) * mask) ** 2)

    for _ in range(5):
        assert loss(s + 1e-3 * rng.normal(size=(2, 2))) > loss(s)


def test_optimal_s_rank_deficient_falls_back():
    # one observed entry cannot determine a 2 x 2 S: the minimum-norm solution still fits it
    x = np.array([[1.0, 2.0], [0.5, -1.0]])
    y = np.array([[1.0, 0.0], [3.0, 1.0]])
    s = optimal_s(x, y, np.array([0]), np.array([1]), np.array([4.0]))
    assert np.isfinite(s).all()
    np.testing.assert_allclose((x @ s @ y.T)[0, 1], 4.0)


def test_trim_drops_only_over_represented_lines():
    rng = np.random.default_rng(0)
    mask = rng.random((50, 30)) < 0.2
    mask[:, 0] = True  # column 0: degree 50, far above twice the average
    mask[0, :] = True  # row 0: degree 30, likewise
    rows, cols = np.nonzero(mask)
    obs = _Observed(mask.shape, rows, cols, np.ones(rows.size))
    keep = _trim(obs, np.random.default_rng(1))
    col_limit = 2 * np.bincount(cols).mean()
    row_limit = 2 * np.bincount(rows).mean()
    over_col = np.bincount(cols) > col_limit
    over_row = np.bincount(rows) > row_limit
    assert over_col[0] and over_row[0]
    # entries in no over-represented line are all kept
    assert keep[~over_col[cols] & ~over_row[rows]].all()
    # an over-represented column keeps ceil(2 d) - 1 of its entries in the column pass (the row
    # pass may drop a few more)
    in_col0 = cols == 0
    assert keep[in_col0 & ~over_row[rows]].sum() <= math.ceil(col_limit) - 1 <= keep[in_col0].sum() + over_row.sum()
    assert keep[rows == 0].sum() <= math.ceil(row_limit) - 1
    # the kept subset is random: another rng keeps another subset
    assert not np.array_equal(keep, _trim(obs, np.random.default_rng(2)))


def test_trim_keeps_everything_for_uniform_degrees():
    mask = np.ones((10, 8), dtype=bool)
    rows, cols = np.nonzero(mask)
    keep = _trim(_Observed(mask.shape, rows, cols, np.ones(rows.size)), np.random.default_rng(0))
    assert keep.all()


# --------------------------------------------------------------------------- missing means missing


def skewed_mask(seed: int, shape: tuple[int, int]) -> np.ndarray:
    """A 30% random mask plus a full first row and column, so that OptSpace's trimming drops entries."""
    mask = random_mask(seed, shape, 0.3)
    mask[:, 0] = True
    mask[0, :] = True
    return mask


def trims(mask: np.ndarray) -> bool:
    rows, cols = np.nonzero(mask)
    return not _trim(_Observed(mask.shape, rows, cols, np.ones(rows.size)), np.random.default_rng(0)).all()


def unit_interval(m: np.ndarray) -> np.ndarray:
    return (np.abs(m) + 0.1) / (np.abs(m).max() + 0.1)


@pytest.mark.parametrize(
    "prepare, fit",
    [
        pytest.param(
            None, lambda m, mask: optspace(m, mask, 3, np.random.default_rng(0), iterations=50), id="optspace"
        ),
        pytest.param(None, lambda m, mask: svd_zero_fill(m, mask, 3), id="svd_zero_fill"),
        pytest.param(None, lambda m, mask: als(m, mask, 3, iterations=20), id="als"),
        pytest.param(
            None,
            lambda m, mask: als(m, mask, 3, np.random.default_rng(0), iterations=20, init="random"),
            id="als_random_init",
        ),
        pytest.param(
            None,
            lambda m, mask: optspace(m, mask, 3, np.random.default_rng(0), iterations=50, precondition=False),
            id="optspace_reference",
        ),
        pytest.param(None, lambda m, mask: svd_zero_fill(m, mask, 3, rescale=False), id="svd_zero_fill_raw"),
        pytest.param(None, lambda m, mask: sgd(m, mask, 3, steps=100), id="masked_sgd_dot"),
        pytest.param(unit_interval, lambda m, mask: sgd(m, mask, 3, h="distance", steps=100), id="masked_sgd_distance"),
        pytest.param(None, lambda m, mask: sgd(m, mask, 3, steps=50, batch_size=64), id="masked_sgd_minibatch"),
    ],
)
def test_results_do_not_depend_on_missing_values(prepare, fit):
    m = low_rank(9)
    if prepare is not None:
        m = prepare(m)
    mask = skewed_mask(0, m.shape)
    assert trims(mask)
    results = [fit(with_missing(m, mask, fill), mask) for fill in (0.0, 1e6, np.nan, -np.inf)]
    for other in results[1:]:
        np.testing.assert_array_equal(other.phi_hat, results[0].phi_hat)
        np.testing.assert_array_equal(other.psi_hat, results[0].psi_hat)
        if isinstance(other, Factors):
            np.testing.assert_array_equal(other.singular_values, results[0].singular_values)


# --------------------------------------------------------------------------- masked SGD


@pytest.mark.slow  # trains to convergence or starts a process: the full tier only
def test_masked_sgd_dot_beats_zero_filled_svd():
    m = low_rank(10)
    mask = random_mask(110, m.shape, 0.5)
    f = sgd(m, mask, 3)
    assert isinstance(f, Factors)
    assert f.phi_hat.shape == (60, 3) and f.psi_hat.shape == (40, 3)
    sgd_error = heldout_rmse(m, mask, f.reconstruct())
    zero_fill_error = heldout_rmse(m, mask, svd_zero_fill(m, mask, 3).reconstruct())
    assert zero_fill_error > 0.3
    assert sgd_error < 0.01 * zero_fill_error
    # balanced split of the learned reconstruction
    np.testing.assert_allclose(f.singular_values, np.linalg.svd(f.reconstruct(), compute_uv=False)[:3], rtol=1e-10)


@pytest.mark.slow  # trains to convergence or starts a process: the full tier only
def test_masked_sgd_distance_fits_distance_matrix():
    m = distance_matrix(0)
    mask = random_mask(111, m.shape, 0.6)
    f = sgd(m, mask, 3, h="distance", gamma=0.9, steps=3000)
    assert isinstance(f, DistanceFactors)
    assert f.gamma == 0.9 and f.phi_hat.shape == (40, 3) and f.psi_hat.shape == (30, 3)
    r = f.reconstruct()
    assert r.shape == m.shape
    assert np.all(r > 0) and np.all(r <= 1)
    np.testing.assert_allclose(r, 0.9 ** cdist(f.phi_hat, f.psi_hat))
    observed_rmse = float(np.sqrt(np.mean((r - m)[mask] ** 2)))
    assert observed_rmse < 1e-4
    assert heldout_rmse(m, mask, r) < 1e-3
    # the dot form of the same rank is a worse fit of this matrix
    dot = sgd(m, mask, 3, steps=3000).reconstruct()
    assert float(np.sqrt(np.mean((dot - m)[mask] ** 2))) > 10 * observed_rmse


def test_masked_sgd_distance_at_zero_distance():
    # targets of exactly 1 need phi_r = psi_c; the zero-distance gradient must not produce NaN
    m = np.ones((4, 3))
    f = sgd(m, np.ones((4, 3), dtype=bool), 2, h="distance", steps=200)
    assert np.isfinite(f.phi_hat).all() and np.isfinite(f.psi_hat).all()
    np.testing.assert_allclose(f.reconstruct(), m, atol=1e-2)
    phi = torch.zeros(1, 2)
    assert np.isfinite(DistanceFactors(phi.numpy(), phi.numpy(), 0.5).reconstruct()).all()


@pytest.mark.parametrize("bad", [-0.1, 0.0, 1.5, -np.inf])
def test_masked_sgd_distance_rejects_unrepresentable_targets(bad):
    m = distance_matrix(1, 6, 5)
    m[2, 3] = bad
    mask = np.ones(m.shape, dtype=bool)
    with pytest.raises(ValueError, match=r"\(0, 1\]|finite"):
        sgd(m, mask, 2, h="distance", steps=1)
    # the same value at a missing entry is fine
    mask[2, 3] = False
    sgd(m, mask, 2, h="distance", steps=1)


def test_masked_sgd_minibatch():
    m = low_rank(11, 20, 15, 2)
    mask = random_mask(112, m.shape, 0.6)
    a = sgd(m, mask, 2, steps=300, batch_size=32)
    b = sgd(m, mask, 2, steps=300, batch_size=32)
    np.testing.assert_array_equal(a.phi_hat, b.phi_hat)
    full = sgd(m, mask, 2, steps=300)
    assert not np.allclose(a.phi_hat, full.phi_hat)
    first = sgd(m, mask, 2, steps=0).reconstruct()
    assert heldout_rmse(m, mask, a.reconstruct()) < heldout_rmse(m, mask, first)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"h": "cosine"}, "h must be"),
        ({"h": "distance", "gamma": 1.0}, "gamma"),
        ({"h": "distance", "gamma": 0.0}, "gamma"),
        ({"steps": -1}, "steps"),
        ({"lr": 0.0}, "lr"),
        ({"batch_size": 0}, "batch_size"),
    ],
)
def test_masked_sgd_bad_options(options, message):
    m = distance_matrix(2, 6, 5)
    with pytest.raises(ValueError, match=message):
        sgd(m, np.ones(m.shape, dtype=bool), 2, **options)


def test_masked_sgd_needs_torch_generator():
    m = low_rank(0, 6, 5, 2)
    with pytest.raises(TypeError, match="torch.Generator"):
        masked_sgd(m, np.ones(m.shape, dtype=bool), 2, generator=np.random.default_rng(0))


# --------------------------------------------------------------------------- determinism


def test_determinism():
    m = low_rank(12)
    mask = skewed_mask(113, m.shape)
    assert trims(mask)  # so the rng is used
    a = optspace(m, mask, 3, np.random.default_rng(5), iterations=30)
    b = optspace(m, mask, 3, np.random.default_rng(5), iterations=30)
    np.testing.assert_array_equal(a.phi_hat, b.phi_hat)
    np.testing.assert_array_equal(a.psi_hat, b.psi_hat)
    c = optspace(m, mask, 3, np.random.default_rng(6), iterations=30)
    assert not np.array_equal(a.phi_hat, c.phi_hat)  # the seed reaches the trimming

    for h, target in (("dot", m), ("distance", distance_matrix(3, 60, 40))):
        a = sgd(target, mask, 3, seed=7, h=h, steps=200)
        b = sgd(target, mask, 3, seed=7, h=h, steps=200)
        np.testing.assert_array_equal(a.phi_hat, b.phi_hat)
        np.testing.assert_array_equal(a.psi_hat, b.psi_hat)
        c = sgd(target, mask, 3, seed=8, h=h, steps=200)
        assert not np.array_equal(a.phi_hat, c.phi_hat)


def test_inputs_not_modified():
    m = low_rank(13)
    mask = random_mask(114, m.shape, 0.5)
    m_missing = with_missing(m, mask, np.nan)
    m_copy, mask_copy = m_missing.copy(), mask.copy()
    optspace(m_missing, mask, 3, np.random.default_rng(0), iterations=5)
    sgd(m_missing, mask, 3, steps=5)
    svd_zero_fill(m_missing, mask, 3)
    np.testing.assert_array_equal(m_missing, m_copy)
    np.testing.assert_array_equal(mask, mask_copy)


# --------------------------------------------------------------------------- zero-filled SVD


def test_svd_zero_fill_by_definition():
    m = low_rank(14, 12, 9, 3)
    mask = random_mask(115, m.shape, 0.5)
    p = mask.mean()
    raw = svd_zero_fill(m, mask, 2, rescale=False)
    ref = svd_factorise(np.where(mask, m, 0.0), 2)
    np.testing.assert_allclose(raw.reconstruct(), ref.reconstruct(), atol=1e-12)
    np.testing.assert_allclose(raw.singular_values, ref.singular_values, atol=1e-12)
    scaled = svd_zero_fill(m, mask, 2)
    np.testing.assert_allclose(scaled.reconstruct(), raw.reconstruct() / p, atol=1e-10)
    # a full mask is plain truncated SVD
    full = svd_zero_fill(m, np.ones(m.shape, dtype=bool), 2)
    np.testing.assert_allclose(full.reconstruct(), svd_factorise(m, 2).reconstruct(), atol=1e-12)


# --------------------------------------------------------------------------- validation


ALL = ["svd_zero_fill", "optspace", "als", "masked_sgd"]


def run(method, matrix, mask, rank):
    return complete(
        method,
        matrix,
        mask,
        rank,
        rng=np.random.default_rng(0),
        generator=torch.Generator().manual_seed(0),
        **({"iterations": 2} if method in ("optspace", "als") else {"steps": 2} if method == "masked_sgd" else {}),
    )


@pytest.mark.parametrize("method", ALL)
def test_validation_errors(method):
    m = low_rank(15, 8, 6, 2)
    mask = random_mask(116, m.shape, 0.6)
    run(method, m, mask, 2)  # fine as is

    no_row = mask.copy()
    no_row[3] = False
    with pytest.raises(ValueError, match=r"every row .* rows \[3\]"):
        run(method, m, no_row, 2)
    no_col = mask.copy()
    no_col[:, 4] = False
    with pytest.raises(ValueError, match=r"every column .* columns \[4\]"):
        run(method, m, no_col, 2)
    for rank in (0, 7, -1):
        with pytest.raises(ValueError, match="rank must lie in"):
            run(method, m, mask, rank)
    with pytest.raises(ValueError, match="rank must be an integer"):
        run(method, m, mask, 2.0)
    with pytest.raises(ValueError, match="mask shape"):
        run(method, m, mask[:-1], 2)
    with pytest.raises(ValueError, match="mask shape"):
        run(method, m, mask.T, 2)
    with pytest.raises(ValueError, match="bool"):
        run(method, m, mask.astype(int), 2)
    with pytest.raises(ValueError, match="2-D"):
        run(method, m[0], mask[0], 1)
    bad = m.copy()
    bad[np.argwhere(mask)[0][0], np.argwhere(mask)[0][1]] = np.nan
    with pytest.raises(ValueError, match="finite"):
        run(method, bad, mask, 2)


def test_single_entry_per_line_is_valid():
    m = np.arange(1.0, 13.0).reshape(4, 3)
    mask = np.zeros((4, 3), dtype=bool)
    mask[[0, 1, 2, 3], [0, 1, 2, 0]] = True
    for method in ALL:
        f = run(method, m, mask, 1)
        assert np.isfinite(f.reconstruct()).all()


def test_complete_dispatch():
    m = low_rank(16, 10, 8, 2)
    full = np.ones(m.shape, dtype=bool)
    mask = random_mask(117, m.shape, 0.6)
    np.testing.assert_array_equal(complete("svd", m, full, 2).phi_hat, svd_factorise(m, 2).phi_hat)
    np.testing.assert_array_equal(
        complete("svd_zero_fill", m, mask, 2, rescale=False).phi_hat, svd_zero_fill(m, mask, 2, rescale=False).phi_hat
    )
    np.testing.assert_array_equal(
        complete("optspace", m, mask, 2, rng=np.random.default_rng(3), iterations=7).phi_hat,
        optspace(m, mask, 2, np.random.default_rng(3), iterations=7).phi_hat,
    )
    np.testing.assert_array_equal(
        complete("als", m, mask, 2, rng=np.random.default_rng(3), iterations=7).phi_hat,
        als(m, mask, 2, iterations=7).phi_hat,
    )
    np.testing.assert_array_equal(
        complete("masked_sgd", m, mask, 2, generator=torch.Generator().manual_seed(4), steps=9).phi_hat,
        sgd(m, mask, 2, seed=4, steps=9).phi_hat,
    )


def test_complete_errors():
    m = low_rank(17, 10, 8, 2)
    mask = random_mask(118, m.shape, 0.6)
    with pytest.raises(ValueError, match="unknown completion method 'softimpute'"):
        complete("softimpute", m, mask, 2)
    with pytest.raises(ValueError, match="'svd' needs every entry observed"):
        complete("svd", m, mask, 2)
    with pytest.raises(ValueError, match="needs rng"):
        complete("optspace", m, mask, 2)
    with pytest.raises(ValueError, match="needs generator"):
        complete("masked_sgd", m, mask, 2)
    with pytest.raises(ValueError, match="takes no options"):
        complete("svd", m, np.ones(m.shape, dtype=bool), 2, iterations=3)
    with pytest.raises(TypeError):
        complete("optspace", m, mask, 2, rng=np.random.default_rng(0), bogus=1)


# --------------------------------------------------------------------------- held-out error


def test_heldout_rmse_by_hand():
    m = np.array([[1.0, 2.0], [3.0, 4.0]])
    mask = np.array([[True, False], [False, True]])
    recon = np.array([[100.0, 2.5], [1.0, -100.0]])  # observed entries are ignored
    assert heldout_rmse(m, mask, recon) == pytest.approx(math.sqrt((0.25 + 4.0) / 2))
    with pytest.raises(ValueError, match="no held-out"):
        heldout_rmse(m, np.ones((2, 2), dtype=bool), recon)
    with pytest.raises(ValueError, match="same shape"):
        heldout_rmse(m, mask, recon[:1])
    with pytest.raises(ValueError, match="bool"):
        heldout_rmse(m, mask.astype(int), recon)


# --------------------------------------------------------------------------- alternating least squares


def als_loop(matrix, mask, rank, ridge, iterations):
    """Plain reference: one ridge regression per row, then per column, with np.linalg.lstsq on the observed entries."""
    v = svd_zero_fill(matrix, mask, rank).psi_hat

    def rows_given(other, m, w):
        out = np.zeros((m.shape[0], rank))
        for r in range(m.shape[0]):
            seen = np.flatnonzero(w[r])
            a = np.vstack([other[seen], math.sqrt(ridge) * np.eye(rank)])
            b = np.concatenate([m[r, seen], np.zeros(rank)])
            out[r] = np.linalg.lstsq(a, b, rcond=None)[0]
        return out

    u = rows_given(v, matrix, mask)
    for _ in range(iterations):
        v = rows_given(u, matrix.T, mask.T)
        u = rows_given(v, matrix, mask)
    return u @ v.T


def test_als_matches_plain_loop():
    m = low_rank(20, 12, 9, 2) + 0.01 * np.random.default_rng(1).normal(size=(12, 9))
    mask = random_mask(120, m.shape, 0.6)
    fast = als(m, mask, 2, ridge=0.05, iterations=6, tol=0.0)
    np.testing.assert_allclose(fast.reconstruct(), als_loop(m, mask, 2, 0.05, 6), rtol=1e-8, atol=1e-10)


def test_als_one_entry_by_hand():
    # rank 1, a 1 x 1 matrix [[m]]: u = m v / (v^2 + ridge) and v = m u / (u^2 + ridge) at the fixed point
    m, ridge = 3.0, 0.5
    f = als(np.array([[m]]), np.array([[True]]), 1, ridge=ridge, iterations=200, tol=0.0)
    # the fixed point u = v = sqrt(m - ridge) (both positive up to sign): u v = m - ridge
    assert f.reconstruct()[0, 0] == pytest.approx(m - ridge, rel=1e-7)


@pytest.mark.parametrize("seed", [0, 1])
def test_als_recovers_rank3_from_half_the_entries(seed):
    m = low_rank(seed)
    mask = random_mask(100 + seed, m.shape, 0.5)
    f = als(m, mask, 3, ridge=1e-9)
    assert relative_error(f.reconstruct(), m) < 1e-5


def test_als_bad_options():
    m = low_rank(21, 8, 6, 2)
    mask = random_mask(121, m.shape, 0.6)
    with pytest.raises(ValueError, match="ridge must be a number > 0"):
        als(m, mask, 2, ridge=0.0)
    with pytest.raises(ValueError, match="iterations must be an integer >= 0"):
        als(m, mask, 2, iterations=-1)
    with pytest.raises(ValueError, match="init must be"):
        als(m, mask, 2, init="zeros")
    with pytest.raises(TypeError, match="needs rng"):
        als(m, mask, 2, init="random")


# --------------------------------------------------------------------------- convergence against the full-data SVD


def ill_conditioned(seed: int, sigma: tuple[float, ...], rows: int = 60, cols: int = 40) -> np.ndarray:
    rng = np.random.default_rng(seed)
    u, _ = np.linalg.qr(rng.normal(size=(rows, len(sigma))))
    v, _ = np.linalg.qr(rng.normal(size=(cols, len(sigma))))
    return (u * np.array(sigma)) @ v.T


def observed_mse(recon, m, mask):
    return float(((recon - m)[mask] ** 2).mean())


def test_reference_optspace_stalls_on_an_ill_conditioned_matrix():
    """What makes the published method stall: its plain gradient step. On an exactly rank-3 matrix with
    sigma_1 / sigma_3 = 30 (four-rooms' Q* at rank 7 has 31) the reference code's 200 iterations leave a
    large error, while the preconditioned (scaled) gradient, same line search, recovers the matrix; with
    sigma_1 / sigma_3 = 1 both do."""
    mask = random_mask(130, (60, 40), 0.5)
    hard = ill_conditioned(0, (30.0, 5.0, 1.0))
    easy = ill_conditioned(0, (1.0, 1.0, 1.0))
    fit = lambda m, pre: optspace(m, mask, 3, np.random.default_rng(0), iterations=200, precondition=pre)  # noqa: E731
    assert relative_error(fit(easy, False).reconstruct(), easy) < 1e-6
    assert relative_error(fit(easy, True).reconstruct(), easy) < 1e-6
    assert relative_error(fit(hard, False).reconstruct(), hard) > 1e-3
    assert relative_error(fit(hard, True).reconstruct(), hard) < 1e-6


def noisy_rank3():
    return low_rank(40) + 0.05 * np.random.default_rng(41).normal(size=(60, 40))


def four_rooms_v_star(four_rooms, four_rooms_mdp):
    from uvfa.core.truth import value_iteration

    return value_iteration(four_rooms_mdp, np.arange(four_rooms_mdp.n_states)).max(axis=2).T  # (S, G)


@pytest.mark.slow  # a few seconds of completion per method
@pytest.mark.parametrize("which, rank", [("rank3", 3), ("four_rooms_v", 7)])
@pytest.mark.parametrize("method", ["optspace", "als", "masked_sgd"])
def test_each_method_fits_observed_entries_as_well_as_the_full_svd(which, rank, method, four_rooms, four_rooms_mdp):
    """Issue 12's bar: at half the entries observed, each method's MSE on the observed entries is within 1.2x
    that of the rank-n SVD of the full matrix on the same entries (a converged completion fits them at least as
    well, since it fits nothing else). svd_zero_fill is the naive baseline and is not held to it."""
    m = noisy_rank3() if which == "rank3" else four_rooms_v_star(four_rooms, four_rooms_mdp)
    mask = random_mask(140, m.shape, 0.5)
    bound = observed_mse(svd_factorise(m, rank).reconstruct(), m, mask)
    f = complete(
        method,
        np.where(mask, m, np.nan),
        mask,
        rank,
        rng=np.random.default_rng(0),
        generator=torch.Generator().manual_seed(0),
        **({"iterations": 200} if method == "optspace" else {"steps": 4000} if method == "masked_sgd" else {}),
    )
    assert observed_mse(f.reconstruct(), m, mask) <= 1.2 * bound
