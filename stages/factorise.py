"""Stage factorise: rank-n truncated SVD, M ~ phi_hat psi_hat^T (Algorithm 1, line 17).

Outputs:
  data/factors/state_embeddings.parquet   t, state, action, e0..e{n-1}   (phi_hat_t)
  data/factors/goal_embeddings.parquet    goal, e0..e{n-1}               (psi_hat_g)
  reports/factorise.json                  reconstruction error (DVC metric)
  reports/factorise/singular_values.csv   index, singular_value, cumulative_energy (DVC plot)
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np
import pandas as pd

from uvfa.core.errors import ConfigError
from uvfa.core.factorise import reconstruction_error, svd_factorise
from uvfa.core.matrix import from_long
from uvfa.data.io import provenance, write_csv, write_json, write_parquet


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--matrix", required=True)
    p.add_argument("--state-embeddings", required=True)
    p.add_argument("--goal-embeddings", required=True)
    p.add_argument("--metrics", required=True)
    p.add_argument("--singular-values", required=True)
    args = p.parse_args()
    cfg = _common.load_params(args.params).config("factorise")
    _common.params_done()
    long = _common.read_parquet(args.matrix, ["t", "state", "action", "goal", "value"])
    if len(long) == 0:
        raise _common.InputError(f"{args.matrix}: has no rows")
    try:
        matrix, t_values, goals = from_long(long["t"].to_numpy(), long["goal"].to_numpy(), long["value"].to_numpy())
    except ValueError as exc:
        raise _common.InputError(f"{args.matrix}: {exc}") from None
    if cfg.rank > min(matrix.shape):
        raise ConfigError(
            f"factorise.rank: must lie in [1, {min(matrix.shape)}] for the {matrix.shape[0]} x {matrix.shape[1]} matrix, got {cfg.rank}"
        )
    factors = svd_factorise(matrix, cfg.rank)
    first = long.drop_duplicates("t").set_index("t").loc[t_values]
    meta = provenance("factorise", {"factorise": _common.as_dict(cfg)}, [args.matrix])
    emb = {f"e{i}": "embedding dimension %d" % i for i in range(cfg.rank)}
    write_parquet(
        args.state_embeddings,
        {
            "t": t_values,
            "state": first["state"].to_numpy(),
            "action": first["action"].to_numpy(),
            **{f"e{i}": factors.phi_hat[:, i] for i in range(cfg.rank)},
        },
        {"t": "transition index", "state": "s_t", "action": "a_t", **{k: f"phi_hat_t, {v}" for k, v in emb.items()}},
        meta,
    )
    write_parquet(
        args.goal_embeddings,
        {"goal": goals, **{f"e{i}": factors.psi_hat[:, i] for i in range(cfg.rank)}},
        {"goal": "training goal g", **{k: f"psi_hat_g, {v}" for k, v in emb.items()}},
        meta,
    )
    errors = reconstruction_error(matrix, factors)
    write_json(args.metrics, {"rank": cfg.rank, "rows": matrix.shape[0], "goals": matrix.shape[1], **errors})
    s = factors.singular_values
    write_csv(
        args.singular_values,
        pd.DataFrame(
            {
                "index": np.arange(1, len(s) + 1),
                "singular_value": s,
                "cumulative_energy": np.cumsum(s**2) / np.sum(s**2),
            }
        ),
    )
    print(f"factorise: rank {cfg.rank}, rmse {errors['rmse']:.3g}, relative error {errors['relative_error']:.3g}")


if __name__ == "__main__":
    _common.run(main)
