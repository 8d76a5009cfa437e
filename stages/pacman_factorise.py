"""Stage pacman_factorise: rank-n truncated SVD of the Ms Pacman matrix, M ~ phi_hat psi_hat^T (Algorithm 1, line 17; supplement C: n = 10).

Outputs:
  pacman/data/factors/state_embeddings.parquet   t, cell, action, e0..e{n-1}   (phi_hat_t)
  pacman/data/factors/goal_embeddings.parquet    pellet, e0..e{n-1}            (psi_hat_g)
  reports/pacman/factorise.json                  rank, shape, reconstruction error (DVC metric)
  reports/pacman/factorise/singular_values.csv   index, singular_value, cumulative_energy (DVC plot)
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np
import pandas as pd

from uvfa.core.errors import ConfigError
from uvfa.core.factorise import reconstruction_error, svd_factorise
from uvfa.core.matrix import from_long
from uvfa.data.io import provenance, read_parquet, write_csv, write_json, write_parquet
from uvfa.experiments.pacman import SECTIONS, as_dict


def main() -> None:
    p = _common.parser(__doc__)
    p.set_defaults(params="pacman/params.yaml")
    p.add_argument("--matrix", required=True)
    p.add_argument("--state-embeddings", required=True)
    p.add_argument("--goal-embeddings", required=True)
    p.add_argument("--metrics", required=True)
    p.add_argument("--singular-values", required=True)
    args = p.parse_args()
    cfg = _common.load_params(args.params, SECTIONS).config("factorise")
    _common.params_done()
    long = read_parquet(args.matrix, ["t", "cell", "action", "pellet", "value"])
    if len(long) == 0:
        raise _common.InputError(f"{args.matrix}: has no rows")
    try:
        matrix, t_values, pellets = from_long(long["t"].to_numpy(), long["pellet"].to_numpy(), long["value"].to_numpy())
    except ValueError as exc:
        raise _common.InputError(f"{args.matrix}: {exc}") from None
    if cfg.rank > min(matrix.shape):
        raise ConfigError(
            f"factorise.rank: must lie in [1, {min(matrix.shape)}] for the "
            f"{matrix.shape[0]} x {matrix.shape[1]} matrix, got {cfg.rank}"
        )
    factors = svd_factorise(matrix, cfg.rank)
    first = long.drop_duplicates("t").set_index("t").loc[t_values]
    meta = provenance("pacman_factorise", {"factorise": as_dict(cfg)}, [args.matrix])
    emb = {f"e{i}": f"embedding dimension {i}" for i in range(cfg.rank)}
    write_parquet(
        args.state_embeddings,
        {
            "t": t_values,
            "cell": first["cell"].to_numpy(),
            "action": first["action"].to_numpy(),
            **{f"e{i}": factors.phi_hat[:, i] for i in range(cfg.rank)},
        },
        {
            "t": "step index",
            "cell": "Pacman's legal cell in s_t",
            "action": "a_t",
            **{k: f"phi_hat_t, {v}" for k, v in emb.items()},
        },
        meta,
    )
    write_parquet(
        args.goal_embeddings,
        {"pellet": pellets, **{f"e{i}": factors.psi_hat[:, i] for i in range(cfg.rank)}},
        {"pellet": "training pellet g", **{k: f"psi_hat_g, {v}" for k, v in emb.items()}},
        meta,
    )
    errors = reconstruction_error(matrix, factors)
    s = factors.singular_values
    energy = np.cumsum(s**2) / max(float(np.sum(s**2)), 1e-300)
    write_json(
        args.metrics,
        {
            "rank": cfg.rank,
            "rows": int(matrix.shape[0]),
            "pellets": int(matrix.shape[1]),
            "energy_kept": float(energy[cfg.rank - 1]),
            **errors,
        },
    )
    write_csv(
        args.singular_values,
        pd.DataFrame({"index": np.arange(1, len(s) + 1), "singular_value": s, "cumulative_energy": energy}),
    )
    print(
        f"pacman_factorise: rank {cfg.rank} of {matrix.shape[0]} x {matrix.shape[1]}, rmse {errors['rmse']:.3g}, "
        f"relative error {errors['relative_error']:.3g}"
    )


if __name__ == "__main__":
    _common.run(main)
