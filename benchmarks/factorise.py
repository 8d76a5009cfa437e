"""Matrix completion side by side: OptSpace, masked SGD and the zero-filled SVD (a benchmark, not a test).

For each matrix and observed fraction, draws one seeded random mask (resampled until every row
and column has an observed entry), fits every method to the same masked matrix and prints the
held-out RMSE (over the entries not observed) and the wall-clock seconds of each fit.

Matrices:
- synthetic rank-3 60 x 40 and rank-5 300 x 200, U V^T with standard Gaussian factors;
- four-rooms V*: V*[s, g] = max_a Q*_g(s, a), (68, 68), fitted at rank 7 (the paper's n for
  the sparsity sweep, Fig. 6). Its entries lie in (0, 1], so the distance form
  h = 0.9 ** ||phi - psi|| of section 5.3 is fitted to it as well.

Runs with one BLAS and one torch thread unless OPENBLAS_NUM_THREADS etc. are set.
Usage: python benchmarks/factorise.py [--seed N] [--quick]

--quick (a smoke run, tests/test_scripts.py): the 60 x 40 and four-rooms matrices at observed fraction 0.5 only, masked
SGD for 100 steps, OptSpace for at most 50 iterations; every method still runs, the numbers mean nothing.
"""

from __future__ import annotations

import argparse
import os
import time

# small dense problems: one BLAS thread is faster and steadier than several on a shared machine
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from uvfa.core.completion import heldout_rmse, masked_sgd, optspace, svd_zero_fill  # noqa: E402
from uvfa.core.factorise import svd_factorise  # noqa: E402
from uvfa.core.truth import value_iteration  # noqa: E402
from uvfa.envs.gridworld import grid_mdp, load_layout  # noqa: E402

FRACTIONS = (0.5, 0.2)


def random_mask(rng: np.random.Generator, shape: tuple[int, int], fraction: float) -> np.ndarray:
    """Each entry observed with probability ``fraction``; redrawn until no row or column is empty."""
    while True:
        mask = rng.random(shape) < fraction
        if mask.any(axis=0).all() and mask.any(axis=1).all():
            return mask


def synthetic(rng: np.random.Generator, rows: int, cols: int, rank: int) -> np.ndarray:
    return rng.normal(size=(rows, rank)) @ rng.normal(size=(cols, rank)).T


def four_rooms_values() -> np.ndarray:
    layout = load_layout("four_rooms")
    q = value_iteration(grid_mdp(layout, 0.9), np.arange(layout.n_states))  # (G, S, A)
    return q.max(axis=2).T  # (S, G)


def timed(fit):
    start = time.perf_counter()
    result = fit()
    return result, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="a smoke run (see above)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    data_rng = np.random.default_rng(args.seed)
    cases = [
        ("rank-3 60x40", synthetic(data_rng, 60, 40, 3), 3, False),
        ("rank-5 300x200", synthetic(data_rng, 300, 200, 5), 5, False),
        ("four-rooms V* 68x68", four_rooms_values(), 7, True),
    ]
    fractions, sgd, opt = FRACTIONS, {}, {}
    if args.quick:
        cases, fractions, sgd, opt = [cases[0], cases[2]], FRACTIONS[:1], {"steps": 100}, {"iterations": 50}
    methods = ["optspace", "sgd dot", "svd zero-fill", "sgd distance"]
    header = f"{'matrix':<20} {'rank':>4} {'obs':>4} {'|E|':>6} {'dof':>6}  " + "  ".join(
        f"{m + ' rmse':>18} {'s':>6}" for m in methods
    )
    print(header)
    print("-" * len(header))
    total_start = time.perf_counter()
    for name, matrix, rank, bounded in cases:
        scale = float(np.sqrt(np.mean(matrix**2)))
        for fraction in fractions:
            mask = random_mask(data_rng, matrix.shape, fraction)
            seed = int(data_rng.integers(2**31))
            fits = {
                "optspace": lambda: optspace(matrix, mask, rank, np.random.default_rng(seed), **opt),
                "sgd dot": lambda: masked_sgd(
                    matrix, mask, rank, h="dot", generator=torch.Generator().manual_seed(seed), **sgd
                ),
                "svd zero-fill": lambda: svd_zero_fill(matrix, mask, rank),
            }
            if bounded:
                fits["sgd distance"] = lambda: masked_sgd(
                    matrix, mask, rank, h="distance", gamma=0.9, generator=torch.Generator().manual_seed(seed), **sgd
                )
            cells = []
            for method in methods:
                if method not in fits:
                    cells.append(f"{'-':>18} {'-':>6}")
                    continue
                factors, seconds = timed(fits[method])
                cells.append(f"{heldout_rmse(matrix, mask, factors.reconstruct()):18.3e} {seconds:6.2f}")
            dof = rank * (sum(matrix.shape) - rank)
            print(f"{name:<20} {rank:>4} {fraction:>4} {int(mask.sum()):>6} {dof:>6}  " + "  ".join(cells))
        best = float(np.sqrt(np.mean((svd_factorise(matrix, rank).reconstruct() - matrix) ** 2)))
        print(
            f"{'':<20} (entry RMS of the matrix {scale:.3f}; RMSE of its best rank-{rank} approximation, "
            f"the truncated SVD of the full matrix: {best:.3e})"
        )
    print(
        f"total {time.perf_counter() - total_start:.1f} s; |E| = observed entries, "
        f"dof = n (R + C - n) degrees of freedom of a rank-n matrix"
    )


if __name__ == "__main__":
    main()
