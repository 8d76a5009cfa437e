"""Stage factorise: rank-n truncated SVD, M ~ phi_hat psi_hat^T (Algorithm 1, line 17).

Outputs (the root pipeline's names; the Ms Pacman pipeline, pacman/dvc.yaml, passes its own):
  data/factors/state_embeddings.parquet   t, state, action, e0..e{n-1}   (phi_hat_t)
  data/factors/goal_embeddings.parquet    goal, e0..e{n-1}               (psi_hat_g)
  reports/factorise.json                  rank, rows, goals, reconstruction error (DVC metric)
  reports/factorise/singular_values.csv   index, singular_value, cumulative_energy (DVC plot)

The matrix is the matrix stage's long table: t, <state column>, action, <goal column>, value. The
options after the paths name what differs between the pipelines; their defaults are the root's.
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import re

import numpy as np
import pandas as pd

from uvfa.core.errors import ConfigError, InputError
from uvfa.core.factorise import reconstruction_error, svd_factorise
from uvfa.core.matrix import from_long
from uvfa.data.io import provenance, read_parquet, write_csv, write_json, write_parquet
from uvfa.pipeline.params import as_dict, load_params, params_done

FIXED_COLUMNS = ("t", "action", "value")
FIXED_KEYS = ("rank", "rows", "rmse", "max_abs_error", "relative_error")


def sections(name: str) -> dict[str, type] | None:
    """The params sections of pipeline ``name`` (None: the root's, _common's default)."""
    if name == "pacman":
        from uvfa.learn.pacman_config import SECTIONS

        return SECTIONS
    return None


def check_names(args) -> None:
    """A ConfigError unless the column names and metrics keys are distinct and clash with no fixed one."""
    columns = {"--state-column": args.state_column, "--goal-column": args.goal_column}
    for flag, name in columns.items():
        if not name or name in FIXED_COLUMNS or re.fullmatch(r"e\d+", name):
            raise ConfigError(
                f"{flag}: must be a column name other than {', '.join(FIXED_COLUMNS)} and e0, e1, ..., got {name!r}"
            )
    if args.state_column == args.goal_column:
        raise ConfigError(f"--state-column, --goal-column: must differ, both are {args.state_column!r}")
    keys = {"--goals-key": args.goals_key, "--energy-key": args.energy_key}
    for flag, key in keys.items():
        if key is not None and (not key or key in FIXED_KEYS):
            raise ConfigError(f"{flag}: must be a metrics key other than {', '.join(FIXED_KEYS)}, got {key!r}")
    if args.goals_key == args.energy_key:
        raise ConfigError(f"--goals-key, --energy-key: must differ, both are {args.goals_key!r}")


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--matrix", required=True)
    p.add_argument("--state-embeddings", required=True)
    p.add_argument("--goal-embeddings", required=True)
    p.add_argument("--metrics", required=True)
    p.add_argument("--singular-values", required=True)
    p.add_argument("--sections", choices=("root", "pacman"), default="root", help="whose params.yaml --params is")
    p.add_argument("--stage-name", default="factorise", help="the stage the tables' provenance names")
    p.add_argument("--state-column", default="state", help="the matrix's state column, kept in the state embeddings")
    p.add_argument("--goal-column", default="goal", help="the matrix's goal column, kept in the goal embeddings")
    p.add_argument("--t-description", default="transition index")
    p.add_argument("--state-description", default="s_t")
    p.add_argument("--goal-description", default="training goal g")
    p.add_argument("--goals-key", default="goals", help="the metrics key of the number of goals")
    p.add_argument("--energy-key", help="the metrics key of the energy share the rank keeps (default: none)")
    args = p.parse_args()
    check_names(args)
    cfg = load_params(args.params, sections(args.sections)).config("factorise")
    params_done()
    state_col, goal_col = args.state_column, args.goal_column
    long = read_parquet(args.matrix, ["t", state_col, "action", goal_col, "value"])
    if len(long) == 0:
        raise InputError(f"{args.matrix}: has no rows")
    try:
        matrix, t_values, goals = from_long(long["t"].to_numpy(), long[goal_col].to_numpy(), long["value"].to_numpy())
    except ValueError as exc:
        raise InputError(f"{args.matrix}: {exc}") from None
    if cfg.rank > min(matrix.shape):
        raise ConfigError(
            f"factorise.rank: must lie in [1, {min(matrix.shape)}] for the {matrix.shape[0]} x {matrix.shape[1]} matrix, got {cfg.rank}"
        )
    factors = svd_factorise(matrix, cfg.rank)
    first = long.drop_duplicates("t").set_index("t").loc[t_values]
    meta = provenance(args.stage_name, {"factorise": as_dict(cfg)}, [args.matrix])
    emb = {f"e{i}": "embedding dimension %d" % i for i in range(cfg.rank)}
    write_parquet(
        args.state_embeddings,
        {
            "t": t_values,
            state_col: first[state_col].to_numpy(),
            "action": first["action"].to_numpy(),
            **{f"e{i}": factors.phi_hat[:, i] for i in range(cfg.rank)},
        },
        {
            "t": args.t_description,
            state_col: args.state_description,
            "action": "a_t",
            **{k: f"phi_hat_t, {v}" for k, v in emb.items()},
        },
        meta,
    )
    write_parquet(
        args.goal_embeddings,
        {goal_col: goals, **{f"e{i}": factors.psi_hat[:, i] for i in range(cfg.rank)}},
        {goal_col: args.goal_description, **{k: f"psi_hat_g, {v}" for k, v in emb.items()}},
        meta,
    )
    errors = reconstruction_error(matrix, factors)
    s = factors.singular_values
    energy = np.cumsum(s**2) / max(float(np.sum(s**2)), 1e-300)  # an all-zero M: 0, not 0/0
    metrics = {"rank": cfg.rank, "rows": matrix.shape[0], args.goals_key: matrix.shape[1], **errors}
    if args.energy_key is not None:
        metrics[args.energy_key] = float(energy[cfg.rank - 1])
    write_json(args.metrics, metrics)
    write_csv(
        args.singular_values,
        pd.DataFrame({"index": np.arange(1, len(s) + 1), "singular_value": s, "cumulative_energy": energy}),
    )
    print(
        f"{args.stage_name}: rank {cfg.rank} of {matrix.shape[0]} x {matrix.shape[1]}, rmse {errors['rmse']:.3g}, "
        f"relative error {errors['relative_error']:.3g}"
    )


if __name__ == "__main__":
    _common.run(main)
