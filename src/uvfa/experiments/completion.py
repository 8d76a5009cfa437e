"""Tabular completion (section 4.1): Figs. 5 and 6, one function per sweep cell.

Hide a fraction of the entries of a state-by-goal value matrix, complete it at rank n from the rest
(uvfa.core.completion), and score the completed values' soft-max policy (supplement A); beside it the rank-n
SVD of the full matrix, the upper bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from uvfa.core.errors import ConfigError
from uvfa.core.factorise import svd_factorise
from uvfa.core.mdp import TabularMDP
from uvfa.core.policy import policy_quality
from uvfa.core.validate import (
    Config,
    check_choice,
    check_each,
    check_fraction,
    check_positive,
    check_positive_int,
    param,
)
from uvfa.experiments.four_rooms import row_params
from uvfa.learn.supervised import observation_mask, q_from_matrix, q_matrix

COMPLETION_METHODS = ("optspace", "masked_sgd", "svd_zero_fill")


@dataclass(frozen=True)
class Fig5Config(Config):
    """``fig5_rank``: tabular completion of the (s, a) x g matrix of Q* against the rank (Fig. 5)."""

    section: ClassVar[str] = "fig5_rank"

    ranks: tuple = param(
        tuple(range(1, 21)), check_each, check_positive_int, what="a list of integers >= 1", convert=int
    )
    """the sweep: completion ranks n, one DVC cell each."""
    sparsity: float = param(0.5, check_fraction)
    """fraction of the (s, a, g) entries hidden, in [0, 1)."""
    seeds: int = param(10, check_positive_int)
    """seeds 0..seeds-1 in every cell."""
    method: str = param("optspace", check_choice, COMPLETION_METHODS)
    """completion method: ``optspace`` | ``masked_sgd`` | ``svd_zero_fill``."""
    iterations: int = param(50, check_positive_int)
    """iteration budget of the method (50 is the reference OptSpace code's default)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""


@dataclass(frozen=True)
class Fig6Config(Config):
    """``fig6_sparsity``: tabular completion against the fraction of hidden entries (Fig. 6), at one rank."""

    section: ClassVar[str] = "fig6_sparsity"

    sparsities: tuple = param((0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8), check_each, check_fraction, convert=float)
    """the sweep: fractions of the (s, a, g) entries hidden, each in [0, 1); one DVC cell each."""
    rank: int = param(7, check_positive_int, what="an integer >= 1")
    """n, the completion rank."""
    seeds: int = param(10, check_positive_int)
    """seeds 0..seeds-1 in every cell."""
    method: str = param("optspace", check_choice, COMPLETION_METHODS)
    """completion method: ``optspace`` | ``masked_sgd`` | ``svd_zero_fill``."""
    iterations: int = param(50, check_positive_int)
    """iteration budget of the method (50 is the reference OptSpace code's default)."""
    tau: float = param(0.05, check_positive)
    """policy-quality temperature."""


def _complete(method: str, matrix: np.ndarray, mask: np.ndarray, rank: int, seed: int, iterations: int) -> np.ndarray:
    """Reconstruction (same shape as ``matrix``) from the observed entries only."""
    from uvfa.core import completion

    observed = np.where(mask, matrix, np.nan)  # missing is missing: nothing of the hidden values reaches the method
    if method == "optspace":
        factors = completion.optspace(observed, mask, rank, np.random.default_rng([seed, 1]), iterations=iterations)
    elif method == "svd_zero_fill":
        factors = completion.svd_zero_fill(observed, mask, rank)
    else:
        import torch

        torch.set_num_threads(1)  # full-batch Adam on a 272 x 68 matrix: threads cost more than they give
        factors = completion.masked_sgd(
            observed, mask, rank, h="dot", steps=iterations, generator=torch.Generator().manual_seed(seed)
        )
    return factors.reconstruct()


def _scores(
    recon: np.ndarray,
    matrix: np.ndarray,
    mask: np.ndarray,
    q_star: np.ndarray,
    mdp: TabularMDP,
    goals: np.ndarray,
    tau: float,
) -> dict:
    q_hat = q_from_matrix(recon, mdp.n_states, mdp.n_actions)
    hidden = ~mask
    err = (recon - matrix) ** 2
    return {
        "policy_quality": float(np.nanmean(policy_quality(q_hat, q_star, mdp, goals, tau))),
        "mse_hidden": float(err[hidden].mean()) if hidden.any() else math.nan,
        "mse_observed": float(err[mask].mean()),
        "mse_all": float(err.mean()),
    }


def completion_rows(
    experiment: str,
    q_star: np.ndarray,
    mdp: TabularMDP,
    rank: int,
    sparsity: float,
    seeds: int,
    method: str,
    iterations: int,
    tau: float,
    rank_param: str = "rank",
    sparsity_param: str = "sparsity",
    params: dict | None = None,
) -> list[dict]:
    """Tabular completion (section 4.1): hide ``sparsity`` of the (s, a) x g entries of Q*, complete at
    ``rank`` from the rest, and score; beside it the rank-n SVD of the full matrix, the upper bound.

    q_star: (G, S, A) for goals 0..G-1. Returns two rows per seed (``method`` and ``svd_full``).
    """
    goals = np.arange(q_star.shape[0])
    matrix = q_matrix(q_star)
    if rank > min(matrix.shape):
        raise ConfigError(
            f"{experiment}.{rank_param}: rank {rank} exceeds the {matrix.shape[0]} x {matrix.shape[1]} matrix"
        )
    bound = svd_factorise(matrix, rank).reconstruct()
    rows = []
    for seed in range(seeds):
        mask = observation_mask(
            matrix.shape, sparsity, np.random.default_rng(seed), param=f"{experiment}.{sparsity_param}"
        )
        dof = rank * (sum(matrix.shape) - rank)
        if mask.sum() < dof:
            raise ConfigError(
                f"{experiment}.{rank_param}: rank {rank} has {dof} degrees of freedom but only {int(mask.sum())} "
                "entries are observed; lower the rank or the sparsity"
            )
        base = {"experiment": experiment, **(params or {}), "rank": rank, "sparsity": sparsity, "seed": seed}
        recon = _complete(method, matrix, mask, rank, seed, iterations)
        rows.append({**base, "method": method, **_scores(recon, matrix, mask, q_star, mdp, goals, tau)})
        rows.append({**base, "method": "svd_full", **_scores(bound, matrix, mask, q_star, mdp, goals, tau)})
    return rows


def fig5_cell(cfg: Fig5Config, q_star: np.ndarray, mdp: TabularMDP, rank: int) -> list[dict]:
    return completion_rows(
        "fig5_rank",
        q_star,
        mdp,
        rank,
        cfg.sparsity,
        cfg.seeds,
        cfg.method,
        cfg.iterations,
        cfg.tau,
        rank_param="ranks",
        params=row_params(cfg),
    )


def fig6_cell(cfg: Fig6Config, q_star: np.ndarray, mdp: TabularMDP, sparsity: float) -> list[dict]:
    return completion_rows(
        "fig6_sparsity",
        q_star,
        mdp,
        cfg.rank,
        sparsity,
        cfg.seeds,
        cfg.method,
        cfg.iterations,
        cfg.tau,
        sparsity_param="sparsities",
        params=row_params(cfg),
    )


EXPERIMENTS = {"fig5_rank": Fig5Config, "fig6_sparsity": Fig6Config}
