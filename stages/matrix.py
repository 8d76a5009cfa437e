"""Stage matrix: M[t, g] = Q_g(s_t, a_t) for every transition and training goal (Algorithm 1, lines 11-16).

Output: data/matrix/values.parquet, long form: t, state, action, goal, value.
Pivot to the T x G matrix with:  pd.read_parquet(path).pivot(index="t", columns="goal", values="value")
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np

from uvfa.core.matrix import to_long, value_matrix
from uvfa.data.experience import read_mcap
from uvfa.data.io import provenance, write_parquet


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--transitions", required=True)
    p.add_argument("--demons", required=True)
    p.add_argument("--out", required=True)
    args = p.parse_args()
    _common.params_done()  # reads no params
    demons = _common.read_parquet(args.demons, ["goal", "state", "action", "value"])
    if len(demons) == 0:
        raise _common.InputError(f"{args.demons}: has no rows")
    goals = np.unique(demons["goal"].to_numpy())
    n_states = int(demons["state"].max()) + 1
    n_actions = int(demons["action"].max()) + 1
    q = _common.read_table_q(args.demons, goals, n_states, n_actions)
    history = read_mcap(args.transitions)
    if history.state.max() >= n_states or history.action.max() >= n_actions:
        raise _common.InputError(
            f"{args.transitions}: has states or actions that {args.demons} has no values for "
            f"({n_states} states, {n_actions} actions)"
        )
    matrix = value_matrix(q, history.state, history.action)  # (T, G)
    meta = provenance("matrix", {}, [args.transitions, args.demons])
    meta["shape"] = list(matrix.shape)
    meta["pivot"] = 'pd.read_parquet(path).pivot(index="t", columns="goal", values="value")'
    write_parquet(
        args.out,
        to_long(matrix, history.t, history.state, history.action, goals),
        {
            "t": "transition index in the history",
            "state": "s_t",
            "action": "a_t",
            "goal": "training goal g",
            "value": "M[t, g] = Q_g(s_t, a_t)",
        },
        meta,
    )
    print(f"matrix: {matrix.shape[0]} x {matrix.shape[1]} -> {args.out}")


if __name__ == "__main__":
    _common.run(main)
