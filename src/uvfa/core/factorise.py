"""Rank-n factorisation of the data matrix, M ~ phi_hat psi_hat^T (section 3.1 stage 1; Algorithm 1, line 17)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Factors:
    """phi_hat: (T, n) row embeddings; psi_hat: (G, n) column embeddings; singular_values: all of M's, descending."""

    phi_hat: np.ndarray
    psi_hat: np.ndarray
    singular_values: np.ndarray

    def reconstruct(self) -> np.ndarray:
        """phi_hat psi_hat^T, (T, G)."""
        return self.phi_hat @ self.psi_hat.T


def svd_factorise(matrix: np.ndarray, rank: int) -> Factors:
    """Truncated SVD: the best rank-n approximation of M in Frobenius norm (Eckart-Young).

    matrix: (T, G), complete. The singular values are split evenly, phi_hat = U_n sqrt(S_n) and
    psi_hat = V_n sqrt(S_n), so h = dot product reconstructs M; each factor's sign is fixed so
    that the largest-magnitude entry of its psi_hat column is positive (SVD signs are arbitrary).
    """
    if matrix.ndim != 2:
        raise ValueError(f"matrix must be 2-D, got shape {matrix.shape}")
    if not 1 <= rank <= min(matrix.shape):
        raise ValueError(
            f"rank must lie in [1, {min(matrix.shape)}] for a {matrix.shape[0]} x {matrix.shape[1]} matrix, got {rank}"
        )
    if not np.isfinite(matrix).all():
        raise ValueError("matrix has missing or non-finite entries; truncated SVD needs a full matrix")
    u, s, vt = np.linalg.svd(matrix, full_matrices=False)
    u, s, v = u[:, :rank], s, vt[:rank].T
    flip = np.sign(v[np.abs(v).argmax(axis=0), np.arange(rank)])
    flip[flip == 0] = 1.0
    root = np.sqrt(s[:rank])
    return Factors(phi_hat=u * flip * root, psi_hat=v * flip * root, singular_values=s)


def reconstruction_error(matrix: np.ndarray, factors: Factors) -> dict:
    """RMSE, max absolute error and relative Frobenius error of the reconstruction."""
    residual = matrix - factors.reconstruct()
    norm = float(np.linalg.norm(matrix))
    return {
        "rmse": float(np.sqrt(np.mean(residual**2))),
        "max_abs_error": float(np.abs(residual).max()),
        "relative_error": float(np.linalg.norm(residual) / norm) if norm > 0 else 0.0,
    }
