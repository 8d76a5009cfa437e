"""Rank-n factorisation of a partially observed data matrix (matrix completion).

Section 4.1 of the paper ("Tabular completion") factorises a sparse data matrix M of
(s, g) values with OptSpace (Keshavan, Oh & Montanari 2009, "Matrix completion from a
few entries", arXiv:0901.3150), and section 3.1 / footnote 4 notes that SGD works for
other choices of h, e.g. the distance form h(a, b) = gamma ** ||a - b||_2 of section 5.3.
This module provides, all for a matrix with a boolean ``mask`` (True = observed):

- :func:`svd_zero_fill`: the naive baseline, a truncated SVD of the zero-filled matrix.
- :func:`optspace`: trimming, rank-n projection and Grassmann-manifold cleaning, after the
  paper above and its reference MATLAB code (``OptSpace.m``, 2009).
- :func:`als`: masked alternating least squares (ridge-regularised), the default of the
  paper-figure experiments: it converges where OptSpace's plain gradient stalls.
- :func:`masked_sgd`: Adam on the squared error over the observed entries, for h = dot
  product or h = distance.
- :func:`complete`: one dispatcher over these and the plain truncated SVD.
- :func:`heldout_rmse`: the RMSE of a reconstruction over the entries *not* observed.

Missing entries are missing, never zero: every function reads the matrix only at the
observed entries, so the values stored at missing entries (0, 1e6, NaN, ...) cannot
change any result. All randomness comes from a generator passed in; there is no global
state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import sparse
from scipy.spatial.distance import cdist

from uvfa.core.factorise import Factors, svd_factorise

if TYPE_CHECKING:
    import torch

__all__ = [
    "COMPLETION_METHODS",
    "DistanceFactors",
    "METHODS",
    "als",
    "complete",
    "complete_factors",
    "heldout_rmse",
    "masked_sgd",
    "optimal_s",
    "optspace",
    "svd_zero_fill",
]

#: The methods :func:`complete` dispatches over.
METHODS = ("svd", "svd_zero_fill", "optspace", "als", "masked_sgd")


@dataclass(frozen=True)
class DistanceFactors:
    """Embeddings for the distance form h(a, b) = gamma ** ||a - b||_2 (section 5.3).

    phi_hat: (R, n) row embeddings; psi_hat: (C, n) column embeddings; gamma in (0, 1).
    """

    phi_hat: np.ndarray
    psi_hat: np.ndarray
    gamma: float

    def reconstruct(self) -> np.ndarray:
        """gamma ** ||phi_hat[r] - psi_hat[c]||_2, (R, C), every entry in (0, 1]."""
        return self.gamma ** cdist(self.phi_hat, self.psi_hat)


# --------------------------------------------------------------------------- validation


def _validate(matrix: Any, mask: Any, rank: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Check the inputs; return (matrix as float64, rows (|E|,), cols (|E|,), values (|E|,)).

    rows, cols are the observed entries in row-major order (as ``np.nonzero`` gives them);
    values = matrix[rows, cols]. Only observed entries are checked for finiteness.
    """
    matrix = np.asarray(matrix)
    mask = np.asarray(mask)
    if matrix.ndim != 2:
        raise ValueError(f"matrix must be 2-D, got shape {matrix.shape}")
    if not (np.issubdtype(matrix.dtype, np.floating) or np.issubdtype(matrix.dtype, np.integer)):
        raise ValueError(f"matrix must hold real numbers, got dtype {matrix.dtype}")
    if mask.shape != matrix.shape:
        raise ValueError(f"mask shape {mask.shape} does not match matrix shape {matrix.shape}")
    if mask.dtype != np.bool_:
        raise ValueError(f"mask must be a bool array (True = observed), got dtype {mask.dtype}")
    if isinstance(rank, (bool, np.bool_)) or not isinstance(rank, (int, np.integer)):
        raise ValueError(f"rank must be an integer, got {rank!r}")
    n_rows, n_cols = matrix.shape
    if not 1 <= rank <= min(n_rows, n_cols):
        raise ValueError(f"rank must lie in [1, {min(n_rows, n_cols)}] for a {n_rows} x {n_cols} matrix, got {rank}")
    empty_rows = np.flatnonzero(~mask.any(axis=1))
    if empty_rows.size:
        raise ValueError(
            f"every row needs at least one observed entry; rows {empty_rows[:10].tolist()} have none"
            + (" (and more)" if empty_rows.size > 10 else "")
        )
    empty_cols = np.flatnonzero(~mask.any(axis=0))
    if empty_cols.size:
        raise ValueError(
            f"every column needs at least one observed entry; columns {empty_cols[:10].tolist()} have none"
            + (" (and more)" if empty_cols.size > 10 else "")
        )
    matrix = matrix.astype(np.float64, copy=False)
    rows, cols = np.nonzero(mask)
    values = matrix[rows, cols]
    if not np.isfinite(values).all():
        bad = np.flatnonzero(~np.isfinite(values))[0]
        raise ValueError(f"observed entries must be finite; entry ({rows[bad]}, {cols[bad]}) is {values[bad]}")
    return matrix, rows, cols, values


def _sign_fixed(phi: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flip each factor so the largest-magnitude entry of its psi column is positive (as svd_factorise)."""
    n = psi.shape[1]
    flip = np.sign(psi[np.abs(psi).argmax(axis=0), np.arange(n)])
    flip[flip == 0] = 1.0
    return phi * flip, psi * flip


def _balanced(x: np.ndarray, s: np.ndarray, y: np.ndarray) -> Factors:
    """The balanced split of M_hat = x s y^T: x (R, n), s (n, n), y (C, n).

    With x = Qx Rx and y = Qy Ry (reduced QR) and Rx s Ry^T = U diag(sigma) V^T (SVD),
    phi_hat = Qx U sqrt(sigma), psi_hat = Qy V sqrt(sigma): exactly the truncated SVD
    factors of M_hat, the convention of uvfa.core.factorise.svd_factorise
    (phi_hat^T phi_hat = psi_hat^T psi_hat = diag(sigma)). singular_values = sigma (n,),
    the singular values of M_hat, descending.
    """
    qx, rx = np.linalg.qr(x)
    qy, ry = np.linalg.qr(y)
    u, sigma, vt = np.linalg.svd(rx @ s @ ry.T)
    root = np.sqrt(sigma)
    phi, psi = _sign_fixed(qx @ u * root, qy @ vt.T * root)
    return Factors(phi_hat=phi, psi_hat=psi, singular_values=sigma)


# --------------------------------------------------------------------------- zero-filled SVD


def svd_zero_fill(matrix: np.ndarray, mask: np.ndarray, rank: int, rescale: bool = True) -> Factors:
    """Naive baseline: truncated SVD of the matrix with its missing entries set to 0.

    matrix: (R, C); mask: (R, C) bool, True = observed; 1 <= rank <= min(R, C).
    With ``rescale`` (the default) the zero-filled matrix is divided by the observed
    fraction p = |E| / (R C), which makes it an unbiased estimate of M under uniform
    sampling; this is OptSpace's rank-n projection step without trimming (Keshavan et al.
    2009, section 1.3: X0 S0 Y0^T / eps = U_n S_n V_n^T / p). Returns
    uvfa.core.factorise.svd_factorise of the filled matrix: phi_hat (R, n), psi_hat (C, n),
    singular_values (min(R, C),) of the filled (and rescaled) matrix.
    """
    matrix, rows, cols, values = _validate(matrix, mask, rank)
    filled = np.zeros(matrix.shape)
    filled[rows, cols] = values
    if rescale:
        filled /= rows.size / filled.size
    return svd_factorise(filled, rank)


# --------------------------------------------------------------------------- OptSpace


def optimal_s(x: np.ndarray, y: np.ndarray, rows: np.ndarray, cols: np.ndarray, values: np.ndarray) -> np.ndarray:
    """S = argmin_S ||P_E(M - x S y^T)||_F^2, (n, n) (OptSpace's ``getoptS``).

    x: (R, n), y: (C, n); rows, cols, values: (|E|,) the observed entries (k, l, M[k, l]).
    Each observed entry is one equation sum_ij x[k, i] y[l, j] S[i, j] = M[k, l], whose
    features are vec(x[k]^T y[l]) (length n^2, row-major, so S = solution.reshape(n, n)).
    Solved, as in the reference code, through the normal equations F^T F vec(S) = F^T m
    (n^2 x n^2; ~10x faster than an SVD-based lstsq of the |E| x n^2 system F), falling back
    to the minimum-norm least-squares solution if F^T F is singular (F rank-deficient).
    """
    n = x.shape[1]
    features = (x[rows][:, :, None] * y[cols][:, None, :]).reshape(rows.size, n * n)
    gram = features.T @ features
    rhs = features.T @ values
    try:
        solution = np.linalg.solve(gram, rhs)
    except np.linalg.LinAlgError:
        solution = np.linalg.lstsq(features, values, rcond=None)[0]
    return solution.reshape(n, n)


class _Observed:
    """The observed entries and the sparse products OptSpace needs, vectorised over entries."""

    def __init__(self, shape: tuple[int, int], rows: np.ndarray, cols: np.ndarray, values: np.ndarray):
        self.shape = shape
        self.rows, self.cols, self.values = rows, cols, values
        # rows is sorted (row-major nonzero), so a CSR matrix can reuse one indptr every time
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=shape[0]))])

    def predict(self, x: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
        """(x s y^T)[k, l] at the observed entries, (|E|,)."""
        return np.einsum("ej,ej->e", x[self.rows] @ s, y[self.cols])

    def sparse(self, entry_values: np.ndarray) -> sparse.csr_matrix:
        """The (R, C) sparse matrix holding ``entry_values`` at the observed entries, zero elsewhere."""
        return sparse.csr_matrix((entry_values, self.cols, self.indptr), shape=self.shape)


def _incoherence(x: np.ndarray, m0: float) -> float:
    """G(x) = sum_i G0(||x_i||^2 / (2 m0 n)), G0(z) = exp((z - 1)^2) - 1 for z >= 1, else 0."""
    z = (x**2).sum(axis=1) / (2 * m0 * x.shape[1])
    with np.errstate(over="ignore"):  # a far-off line-search trial point may overflow to inf: rejected
        return float(np.where(z < 1, 0.0, np.expm1((z - 1) ** 2)).sum())


def _incoherence_grad(x: np.ndarray, m0: float) -> np.ndarray:
    """dG/dx, (R, n)."""
    n = x.shape[1]
    z = (x**2).sum(axis=1) / (2 * m0 * n)
    with np.errstate(over="ignore"):
        w = np.where(z < 1, 0.0, 2 * np.exp((z - 1) ** 2) * (z - 1))
    return x * w[:, None] / (m0 * n)


def _objective(obs: _Observed, x, s, y, rho: float, m0: float) -> float:
    """F(x, y) = ||P_E(x s y^T - M)||_F^2 / 2 + rho (G(x) + G(y)) at fixed s (``F_t``)."""
    f = 0.5 * float(np.sum((obs.predict(x, s, y) - obs.values) ** 2))
    if rho:
        f += rho * (_incoherence(x, m0) + _incoherence(y, m0))
    return f


def _gradient(obs: _Observed, x, s, y, residual, rho: float, m0: float) -> tuple[np.ndarray, np.ndarray]:
    """OptSpace's ``gradF_t``: the Grassmann gradient (W (R, n), Z (C, n)) of F at (x, y), fixed s.

    residual: (|E|,) = (x s y^T - M) at the observed entries. With D = P_E(x s y^T - M),
    W = D y s^T + x Qx, Qx = -x^T D y s^T / R, i.e. the Euclidean gradient projected off
    span(x) (an orthogonal projection when x^T x = R I); likewise Z = D^T x s + y Qy,
    Qy = -y^T D^T x s / C; plus rho G'(x), rho G'(y).
    """
    d = obs.sparse(residual)
    dys = d @ (y @ s.T)  # (R, n)
    dtxs = d.T @ (x @ s)  # (C, n)
    w = dys - x @ (x.T @ dys) / x.shape[0]
    z = dtxs - y @ (y.T @ dtxs) / y.shape[0]
    if rho:
        w = w + rho * _incoherence_grad(x, m0)
        z = z + rho * _incoherence_grad(y, m0)
    return w, z


def _trim(obs: _Observed, rng: np.random.Generator) -> np.ndarray:
    """Trimming: bool (|E|,), True for the observed entries kept in the trimmed copy.

    As in the reference code: each column whose degree (observed entries) exceeds twice the
    average column degree d keeps a uniformly random ceil(2 d) - 1 of its entries and drops
    the rest; then the same for rows (degrees and subsets taken from the untrimmed E). Only
    the copy used for the rank-n projection is trimmed; the cleaning step uses every entry.
    """
    keep = np.ones(obs.rows.size, dtype=bool)
    for index, size in ((obs.cols, obs.shape[1]), (obs.rows, obs.shape[0])):
        degree = np.bincount(index, minlength=size)
        limit = 2 * degree.mean()
        key = rng.random(index.size)
        order = np.lexsort((key, index))  # entries grouped by line, random order within a line
        start = np.concatenate([[0], np.cumsum(degree)[:-1]])
        position = np.empty(index.size, dtype=np.int64)
        position[order] = np.arange(index.size) - start[index[order]]
        keep &= ~((degree[index] > limit) & (position >= math.ceil(limit) - 1))
    return keep


def optspace(
    matrix: np.ndarray,
    mask: np.ndarray,
    rank: int,
    rng: np.random.Generator,
    iterations: int = 1000,
    tol: float = 1e-10,
    rho: float = 0.0,
    m0: float = 1e4,
    return_history: bool = False,
    precondition: bool = True,
):
    """OptSpace matrix completion (Keshavan, Oh & Montanari 2009; their MATLAB ``OptSpace.m``).

    matrix: (R, C), read only where ``mask`` (R, C bool) is True; rank n in [1, min(R, C)];
    rng: used only by the trimming step. Returns Factors with phi_hat (R, n), psi_hat (C, n),
    M ~ phi_hat @ psi_hat.T, and singular_values (n,) the singular values of that
    reconstruction (see below); with ``return_history`` also the list of fit errors dist[i].

    Steps, as in the reference code:

    0. Rescale the observed entries by a = sqrt(|E| n / ||P_E(M)||_F^2), so their RMS is
       sqrt(n); this makes the fixed initial line-search step and ``tol`` scale-free. The
       result is rescaled back at the end.
    1. Trimming (:func:`_trim`): drop, from a copy, entries of over-represented columns and
       rows (degree > 2x the average), keeping a random subset drawn from ``rng``.
    2. Rank-n projection: SVD of the trimmed, zero-filled matrix; X0 = U_n sqrt(R),
       Y0 = V_n sqrt(C) (the reference's S0 = Sigma_n / eps, eps = |E| / sqrt(R C), is
       replaced at once by the optimal S, as there).
    3. Cleaning: gradient descent on the Grassmann manifold (pairs of n-dimensional column
       spaces) of F(X, Y) = min_S ||P_E(M - X S Y^T)||_F^2 / 2 + rho (G(X) + G(Y)):
       S by least squares (:func:`optimal_s`); gradient
       W = P_E(X S Y^T - M) Y S^T + X Qx, Qx = X^T P_E(M - X S Y^T) Y S^T / R, and
       Z = P_E(X S Y^T - M)^T X S + Y Qy, Qy = Y^T P_E(M - X S Y^T)^T X S / C (plus
       rho G'); Armijo line search from t = -0.1, halving up to 20 times, accepting when
       F(X + tW, Y + tZ) - F(X, Y) <= t ||(W, Z)||_F^2 / 2 at fixed S (the last t is taken
       if none is accepted, as there); X += tW, Y += tZ, re-solve S. Stop once
       dist = ||P_E(M - X S Y^T)||_F / sqrt(|E|) < tol, measured on the rescaled matrix of
       step 0 (so ``tol`` is relative to an entry RMS of sqrt(n)), or after ``iterations``.
       rho = 0 (the reference default) switches the incoherence regulariser G off; m0 is
       its scale (reference default 1e4).

    ``precondition`` (default True; False is the reference code). The plain Grassmann gradient
    stalls on an ill-conditioned matrix: the line search can only accept a step that is safe for
    the largest singular direction, so the error along the n-th shrinks by about
    1 - (sigma_n / sigma_1)^2 per iteration. Four-rooms' Q* at rank 7 has sigma_1 / sigma_7 = 31:
    after 500 iterations the fit to the observed entries is still 2.4x that of the rank-7 SVD of
    the full matrix (tests/test_completion.py shows the stall on a synthetic matrix). With
    ``precondition`` the directions are W (S S^T)^-1 ||S||^2 and Z (S^T S)^-1 ||S||^2 (the scaled
    gradient of Tong, Ma & Chi 2021, "Accelerating ill-conditioned low-rank matrix estimation via
    scaled gradient descent"), which makes the step size independent of the conditioning; the
    Armijo test then uses the slope <(W, Z), direction>. Same fixed point, same line search.

    Output: M_hat = X S Y^T / a. Instead of the reference's X, S, Y (whose split depends on
    the scaling of X and Y) this returns the balanced split of M_hat, i.e. its truncated
    SVD U diag(sigma) V^T as phi_hat = U sqrt(sigma), psi_hat = V sqrt(sigma), signs fixed
    as in uvfa.core.factorise.svd_factorise; singular_values = sigma, which equals
    sqrt(R C) x the singular values of the final S / a when X^T X = R I and Y^T Y = C I.

    Defaults: the reference uses 50 iterations and tol 1e-6; here 1000 and 1e-10, so exact
    low-rank matrices are recovered to ~1e-9 relative error (iterations stop at tol).
    """
    matrix, rows, cols, values = _validate(matrix, mask, rank)
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if iterations < 0:
        raise ValueError(f"iterations must be >= 0, got {iterations}")
    n_rows, n_cols = matrix.shape
    n = int(rank)
    norm = float(np.linalg.norm(values))
    if norm == 0.0:  # every observed entry is 0: the completion is the zero matrix
        zeros = Factors(np.zeros((n_rows, n)), np.zeros((n_cols, n)), np.zeros(n))
        return (zeros, [0.0]) if return_history else zeros
    scale = math.sqrt(rows.size * n) / norm
    obs = _Observed(matrix.shape, rows, cols, values * scale)

    # 1-2. trimming and rank-n projection
    keep = _trim(obs, rng)
    trimmed = np.zeros(matrix.shape)
    trimmed[rows[keep], cols[keep]] = obs.values[keep]
    u, _, vt = np.linalg.svd(trimmed, full_matrices=False)
    x = u[:, :n] * math.sqrt(n_rows)
    y = vt[:n].T * math.sqrt(n_cols)
    s = optimal_s(x, y, obs.rows, obs.cols, obs.values)

    # 3. cleaning
    root_e = math.sqrt(rows.size)
    residual = obs.predict(x, s, y) - obs.values
    history = [float(np.linalg.norm(residual)) / root_e]
    for _ in range(iterations):
        if history[-1] < tol:
            break
        w, z = _gradient(obs, x, s, y, residual, rho, m0)
        if precondition:
            c = float(np.linalg.norm(s, 2)) ** 2  # keeps the reference's step scale for a well-conditioned S
            dw = w @ np.linalg.pinv(s @ s.T) * c
            dz = z @ np.linalg.pinv(s.T @ s) * c
        else:
            dw, dz = w, z
        slope = float(np.sum(w * dw) + np.sum(z * dz))  # ||(W, Z)||^2 without preconditioning
        f0 = _objective(obs, x, s, y, rho, m0)
        t = -0.1
        for _ in range(20):
            if _objective(obs, x + t * dw, s, y + t * dz, rho, m0) - f0 <= 0.5 * t * slope:
                break
            t /= 2
        x = x + t * dw
        y = y + t * dz
        s = optimal_s(x, y, obs.rows, obs.cols, obs.values)
        residual = obs.predict(x, s, y) - obs.values
        history.append(float(np.linalg.norm(residual)) / root_e)

    factors = _balanced(x, s / scale, y)
    return (factors, history) if return_history else factors


# --------------------------------------------------------------------------- alternating least squares


def _ridge_rows(weights: np.ndarray, filled: np.ndarray, other: np.ndarray, ridge: float) -> np.ndarray:
    """argmin_u sum_c w[r, c] (filled[r, c] - u_r . other_c)^2 + ridge ||u_r||^2 for every row r at once.

    weights: (R, C) 0/1; filled: (R, C), 0 where not observed; other: (C, n). Returns (R, n).
    """
    n = other.shape[1]
    outer = (other[:, :, None] * other[:, None, :]).reshape(other.shape[0], n * n)
    gram = (weights @ outer).reshape(-1, n, n) + ridge * np.eye(n)
    return np.linalg.solve(gram, (filled @ other)[..., None])[..., 0]


def als(
    matrix: np.ndarray,
    mask: np.ndarray,
    rank: int,
    rng: np.random.Generator | None = None,
    iterations: int = 500,
    ridge: float = 0.01,
    tol: float = 1e-9,
    init: str = "svd",
) -> Factors:
    """Masked alternating least squares: M ~ phi_hat psi_hat^T fitted on the observed entries only.

    matrix: (R, C), read only where ``mask`` (R, C bool) is True; rank n in [1, min(R, C)].
    Minimises sum_{(r, c) in E} (M[r, c] - u_r . v_c)^2 + ridge (||U||_F^2 + ||V||_F^2) by exact
    ridge regressions, all rows of U given V, then all rows of V given U (each a batch of n x n
    systems), until the objective improves by less than ``tol`` (relative) or ``iterations``
    sweeps. ``ridge`` > 0 keeps every system solvable (a row with fewer than n observed entries);
    it also shrinks the embeddings, which matters at a rank near the number of observed entries
    per row: on four-rooms' Q* at half the entries hidden and rank 20 (34 observed entries per row),
    ridge 1e-6 fits the observed entries to MSE 4e-5 but the hidden ones only to 0.15, ridge 0.01
    to 0.0009 (values lie in [0, 1]; at rank 7 the two differ by under 1%). ``init`` 'svd': V from the rank-n SVD of the rescaled zero-filled matrix
    (:func:`svd_zero_fill`, deterministic; ``rng`` unused); 'random': V ~ N(0, 1/n) from ``rng``.
    Returns the balanced split of U V^T (as :func:`optspace`), singular_values (n,).
    """
    matrix, rows, cols, values = _validate(matrix, mask, rank)
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 0:
        raise ValueError(f"iterations must be an integer >= 0, got {iterations!r}")
    if not (isinstance(ridge, (int, float)) and math.isfinite(ridge) and ridge > 0):
        raise ValueError(f"ridge must be a number > 0, got {ridge!r}")
    if init not in ("svd", "random"):
        raise ValueError(f"init must be 'svd' or 'random', got {init!r}")
    n = int(rank)
    weights = np.zeros(matrix.shape)
    weights[rows, cols] = 1.0
    filled = np.zeros(matrix.shape)
    filled[rows, cols] = values  # missing entries stay 0 and have weight 0: never read
    if init == "svd":
        v = svd_zero_fill(matrix, mask, n).psi_hat
    else:
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"init 'random' needs rng, a numpy.random.Generator, got {type(rng).__name__}")
        v = rng.normal(0.0, 1.0 / math.sqrt(n), size=(matrix.shape[1], n))
    u = _ridge_rows(weights, filled, v, ridge)
    previous = math.inf
    for _ in range(iterations):
        v = _ridge_rows(weights.T, filled.T, u, ridge)
        u = _ridge_rows(weights, filled, v, ridge)
        fit = np.einsum("ej,ej->e", u[rows], v[cols]) - values
        objective = float(fit @ fit) + ridge * float(np.sum(u * u) + np.sum(v * v))
        if previous - objective <= tol * max(objective, 1e-300):
            break
        previous = objective
    return _balanced(u, np.eye(n), v)


# --------------------------------------------------------------------------- masked SGD


def masked_sgd(
    matrix: np.ndarray,
    mask: np.ndarray,
    rank: int,
    h: str = "dot",
    gamma: float = 0.9,
    steps: int = 2000,
    lr: float = 0.05,
    generator: torch.Generator | None = None,
    batch_size: int | None = None,
    init_scale: float | None = None,
) -> Factors | DistanceFactors:
    """Embeddings by Adam on the squared error over the observed entries only (section 3.1, footnote 4).

    matrix: (R, C), read only where ``mask`` (R, C bool) is True; rank n in [1, min(R, C)].
    Learns phi_hat (R, n) and psi_hat (C, n) minimising mean_{(r, c) in E} (h(phi_r, psi_c) - M[r, c])^2:

    - h = 'dot': h(a, b) = a . b, so M ~ phi_hat psi_hat^T. Returned as the balanced split
      of the learned reconstruction (a Factors exactly like svd_factorise of phi psi^T, signs
      fixed, singular_values (n,) its singular values), which removes the learned factors'
      arbitrary invertible mixing but not the reconstruction.
    - h = 'distance': h(a, b) = gamma ** ||a - b||_2 (section 5.3), values in (0, 1]; every
      observed target must lie in (0, 1] (a target <= 0 or > 1 cannot be represented, so it
      raises ValueError). Returns DistanceFactors(phi_hat, psi_hat, gamma). The gradient of
      the norm at distance 0 is taken as 0.

    Optimisation: torch, float64, Adam (default betas) with learning rate ``lr`` for
    ``steps`` steps. ``batch_size`` None (default) is full-batch gradient descent over all
    observed entries, so the only randomness is the initialisation; an integer draws each
    minibatch of observed entries uniformly with replacement from ``generator``. Initial
    embeddings are N(0, init_scale^2) from ``generator``; the default init_scale is
    (rms / sqrt(n)) ** 0.5 for 'dot' (so initial products have the targets' RMS, rms = RMS of
    the observed targets) and 0.1 for 'distance'. Deterministic for a given generator state.
    torch's thread count is left alone; for tensors this small one thread
    (torch.set_num_threads(1), as stages/regress.py does) is several times faster on a busy CPU.
    """
    import torch  # here, not at the top: the stages that complete by SVD or ALS do not pay torch's import (~4 s)

    matrix, rows, cols, values = _validate(matrix, mask, rank)
    if h not in ("dot", "distance"):
        raise ValueError(f"h must be 'dot' or 'distance', got {h!r}")
    if not isinstance(generator, torch.Generator):
        raise TypeError(f"generator must be a torch.Generator, got {type(generator).__name__}")
    if steps < 0:
        raise ValueError(f"steps must be >= 0, got {steps}")
    if not lr > 0:
        raise ValueError(f"lr must be > 0, got {lr}")
    if batch_size is not None and batch_size < 1:
        raise ValueError(f"batch_size must be None (full batch) or >= 1, got {batch_size}")
    if h == "distance":
        if not 0.0 < gamma < 1.0:
            raise ValueError(f"gamma must lie in (0, 1) for the distance form, got {gamma}")
        bad = np.flatnonzero((values <= 0.0) | (values > 1.0))
        if bad.size:
            k = bad[0]
            raise ValueError(
                f"the distance form gamma ** ||phi - psi|| takes values in (0, 1] only; observed entry "
                f"({rows[k]}, {cols[k]}) is {values[k]} ({bad.size} observed entries lie outside (0, 1])"
            )
    n_rows, n_cols = matrix.shape
    n = int(rank)
    if init_scale is None:
        rms = float(np.sqrt(np.mean(values**2)))
        init_scale = math.sqrt(rms / math.sqrt(n)) if h == "dot" and rms > 0 else 0.1
    dtype = torch.float64
    phi = (torch.randn(n_rows, n, generator=generator, dtype=dtype) * init_scale).requires_grad_()
    psi = (torch.randn(n_cols, n, generator=generator, dtype=dtype) * init_scale).requires_grad_()
    r_all = torch.from_numpy(rows)
    c_all = torch.from_numpy(cols)
    v_all = torch.from_numpy(values.copy())
    log_gamma = math.log(gamma) if h == "distance" else 0.0

    def predict(r: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        a, b = phi[r], psi[c]
        if h == "dot":
            return (a * b).sum(dim=1)
        sq = ((a - b) ** 2).sum(dim=1)
        positive = sq > 0
        dist = torch.where(positive, torch.sqrt(torch.where(positive, sq, torch.ones_like(sq))), torch.zeros_like(sq))
        return torch.exp(log_gamma * dist)

    optimiser = torch.optim.Adam([phi, psi], lr=lr)
    for _ in range(steps):
        if batch_size is None:
            r, c, v = r_all, c_all, v_all
        else:
            pick = torch.randint(rows.size, (batch_size,), generator=generator)
            r, c, v = r_all[pick], c_all[pick], v_all[pick]
        optimiser.zero_grad(set_to_none=True)
        loss = torch.mean((predict(r, c) - v) ** 2)
        loss.backward()
        optimiser.step()

    phi_np = phi.detach().numpy().copy()
    psi_np = psi.detach().numpy().copy()
    if h == "distance":
        return DistanceFactors(phi_hat=phi_np, psi_hat=psi_np, gamma=float(gamma))
    return _balanced(phi_np, np.eye(n), psi_np)


# --------------------------------------------------------------------------- dispatcher and error


def complete(
    method: str,
    matrix: np.ndarray,
    mask: np.ndarray,
    rank: int,
    *,
    rng: np.random.Generator | None = None,
    generator: torch.Generator | None = None,
    **options,
) -> Factors | DistanceFactors:
    """Rank-n factorisation of a masked matrix by ``method`` (one of :data:`METHODS`).

    matrix, mask: (R, C), mask bool with True = observed; rank n. ``options`` go to the method.

    - 'svd': uvfa.core.factorise.svd_factorise; only for a full mask (else ValueError).
    - 'svd_zero_fill': :func:`svd_zero_fill` (option ``rescale``).
    - 'optspace': :func:`optspace`; needs ``rng`` (numpy Generator).
    - 'als': :func:`als` (``rng`` is passed on; used only by ``init='random'``).
    - 'masked_sgd': :func:`masked_sgd`; needs ``generator`` (torch Generator).
    """
    if method not in METHODS:
        raise ValueError(f"unknown completion method {method!r}; choose one of {', '.join(METHODS)}")
    if method == "svd":
        if options:
            raise ValueError(f"method 'svd' takes no options, got {sorted(options)}")
        full, _, _, _ = _validate(matrix, mask, rank)
        if not np.asarray(mask).all():
            raise ValueError(
                f"method 'svd' needs every entry observed, but {int((~np.asarray(mask)).sum())} are "
                f"missing; use 'optspace', 'masked_sgd' or 'svd_zero_fill' for a partial mask"
            )
        return svd_factorise(full, rank)
    if method == "svd_zero_fill":
        return svd_zero_fill(matrix, mask, rank, **options)
    if method == "optspace":
        if rng is None:
            raise ValueError("method 'optspace' needs rng=np.random.Generator (it seeds the trimming step)")
        return optspace(matrix, mask, rank, rng, **options)
    if method == "als":
        return als(matrix, mask, rank, rng, **options)
    if generator is None:
        raise ValueError("method 'masked_sgd' needs generator=torch.Generator (it seeds the initialisation)")
    return masked_sgd(matrix, mask, rank, generator=generator, **options)


def heldout_rmse(matrix: np.ndarray, mask: np.ndarray, reconstruction: np.ndarray) -> float:
    """RMSE of ``reconstruction`` against ``matrix`` over the entries NOT in ``mask``.

    matrix, reconstruction: (R, C); mask: (R, C) bool, True = observed (used for fitting).
    matrix must hold the true values at the held-out entries. ValueError if nothing is held out.
    """
    matrix = np.asarray(matrix, dtype=np.float64)
    reconstruction = np.asarray(reconstruction, dtype=np.float64)
    mask = np.asarray(mask)
    if mask.dtype != np.bool_:
        raise ValueError(f"mask must be a bool array (True = observed), got dtype {mask.dtype}")
    if not matrix.shape == mask.shape == reconstruction.shape:
        raise ValueError(
            f"matrix {matrix.shape}, mask {mask.shape} and reconstruction {reconstruction.shape} "
            "must have the same shape"
        )
    held = ~mask
    if not held.any():
        raise ValueError("the mask observes every entry; there is no held-out entry to score")
    truth = matrix[held]
    if not np.isfinite(truth).all():
        raise ValueError("matrix must hold finite true values at every held-out entry")
    return float(np.sqrt(np.mean((reconstruction[held] - truth) ** 2)))


#: the completion methods of the experiments' cells (:func:`complete_factors`); ``svd`` of the full matrix is their
#: bound, not a method
COMPLETION_METHODS = ("als", "optspace", "masked_sgd", "svd_zero_fill")


def complete_factors(
    method: str,
    matrix: np.ndarray,
    mask: np.ndarray,
    rank: int,
    seed: int,
    iterations: int = 50,
    ridge: float = 0.05,
    steps: int = 2000,
) -> Factors:
    """Rank-n factors phi_hat (R, n), psi_hat (C, n) of ``matrix`` (R, C) from its observed entries only
    (:func:`complete`); ``.reconstruct()`` is phi_hat psi_hat^T, the paper's phi_hat^T psi_hat.

    Each method gets its own budget: ``als`` ``iterations`` sweeps at ``ridge``; ``optspace`` ``iterations``
    cleaning steps (trimming seeded by [seed, 1]); ``masked_sgd`` ``steps`` Adam steps (h = dot product,
    initialisation seeded by ``seed``); ``svd_zero_fill`` none.
    """
    if method not in COMPLETION_METHODS:
        raise ValueError(f"method must be one of {', '.join(COMPLETION_METHODS)}, got {method!r}")
    observed = np.where(mask, matrix, np.nan)  # missing is missing: nothing of the hidden values reaches the method
    if method == "als":
        factors = complete("als", observed, mask, rank, iterations=iterations, ridge=ridge)
    elif method == "optspace":
        factors = complete(
            "optspace", observed, mask, rank, rng=np.random.default_rng([seed, 1]), iterations=iterations
        )
    elif method == "svd_zero_fill":
        factors = complete("svd_zero_fill", observed, mask, rank)
    else:
        import torch

        torch.set_num_threads(1)  # full-batch Adam on a small matrix: threads cost more than they give
        factors = complete(
            "masked_sgd", observed, mask, rank, generator=torch.Generator().manual_seed(seed), h="dot", steps=steps
        )
    return factors
