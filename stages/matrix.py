"""Stage matrix: M[t, g] = Q_g(s_t, a_t) for every transition and training goal (Algorithm 1, lines 11-16).

matrix.rows: transitions (a row per transition, as Algorithm 1) or distinct (a row per distinct (s_t, a_t) of
the history, t its first transition).

Output: data/matrix/values.parquet, long form: t, state, action, goal, value, count (transitions the row stands for).
Pivot to the T x G matrix with:  pd.read_parquet(path).pivot(index="t", columns="goal", values="value")
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np

from uvfa.core.errors import InputError
from uvfa.core.matrix import distinct_rows, to_long, value_matrix
from uvfa.data.experience import read_mcap
from uvfa.data.io import provenance, read_parquet, write_parquet
from uvfa.data.tables import read_table_q
from uvfa.pipeline.params import as_dict, load_params, params_done


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--transitions", required=True)
    p.add_argument("--demons", required=True)
    p.add_argument("--out", required=True)
    args = p.parse_args()
    cfg = load_params(args.params).config("matrix")
    params_done()
    demons = read_parquet(args.demons, ["goal", "state", "action", "value"])
    if len(demons) == 0:
        raise InputError(f"{args.demons}: has no rows")
    goals = np.unique(demons["goal"].to_numpy())
    n_states = int(demons["state"].max()) + 1
    n_actions = int(demons["action"].max()) + 1
    q = read_table_q(args.demons, goals, n_states, n_actions)
    history = read_mcap(args.transitions)
    if history.state.max() >= n_states or history.action.max() >= n_actions:
        raise InputError(
            f"{args.transitions}: has states or actions that {args.demons} has no values for "
            f"({n_states} states, {n_actions} actions)"
        )
    if cfg.rows == "distinct":
        first, count = distinct_rows(history.state, history.action, n_actions)
    else:
        first, count = np.arange(len(history)), np.ones(len(history), dtype=np.int64)
    t, state, action = history.t[first], history.state[first], history.action[first]
    matrix = value_matrix(q, state, action)  # (rows, G)
    meta = provenance("matrix", {"matrix": as_dict(cfg)}, [args.transitions, args.demons])
    meta["shape"] = list(matrix.shape)
    meta["pivot"] = 'pd.read_parquet(path).pivot(index="t", columns="goal", values="value")'
    write_parquet(
        args.out,
        to_long(matrix, t, state, action, goals, count),
        {
            "t": "transition index in the history (matrix.rows: distinct, the pair's first transition)",
            "state": "s_t",
            "action": "a_t",
            "goal": "training goal g",
            "value": "M[t, g] = Q_g(s_t, a_t)",
            "count": "transitions of the history with this (s_t, a_t) that the row stands for (1 with matrix.rows: transitions)",
        },
        meta,
    )
    print(f"matrix: {matrix.shape[0]} x {matrix.shape[1]} -> {args.out}")


if __name__ == "__main__":
    _common.run(main)
