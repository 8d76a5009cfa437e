"""One cell of a sweep experiment (see experiments/dvc.yaml): rows for every seed, as CSV.

  python stages/experiment_cell.py fig5_rank --value 7 --out reports/experiments/fig5_rank/cells/rank_7.csv

fig8_extrapolation cells also write --values-out (the learned Q of the figure's test goals) and
fig3_learning_curves cells --timings-out (wall-clock seconds per curve point, kept out of the
results so that the same params and seed give the same rows).
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np
import pandas as pd

from uvfa.core.errors import ConfigError
from uvfa.data.io import write_csv
from uvfa.experiments import four_rooms as experiments

import _experiments

# name -> type of the sweep value
CELLS = {
    "fig5_rank": int,
    "fig6_sparsity": float,
    "fig7_interpolation": int,
    "fig8_extrapolation": int,
    "fig3_learning_curves": str,
}


def main() -> None:
    p = _common.parser(__doc__)
    p.set_defaults(params="experiments/params.yaml")
    p.add_argument("experiment", help=", ".join(CELLS))
    p.add_argument("--value", required=True, help="the sweep value of this cell")
    p.add_argument("--out", required=True, help="CSV of the cell's rows")
    p.add_argument("--values-out", help="fig8_extrapolation: CSV of learned values for the figure's test goals")
    p.add_argument("--timings-out", help="fig3_learning_curves: CSV of seconds per curve point")
    p.add_argument("--states", required=True)
    p.add_argument("--dynamics", required=True)
    p.add_argument("--q-star", required=True)
    args = p.parse_args()
    if args.experiment not in CELLS:
        raise ConfigError(f"experiment: unknown sweep {args.experiment!r}; known are {', '.join(CELLS)}")
    kind = CELLS[args.experiment]
    cfg = _experiments.cell_config(_common.load_params(args.params, _experiments.SECTIONS), args.experiment)
    _common.params_done()
    try:
        value = kind(args.value)
    except ValueError:
        raise ConfigError(f"--value: must be a {kind.__name__}, got {args.value!r}") from None
    if args.experiment == "fig8_extrapolation" and not args.values_out:
        raise ConfigError("--values-out: required for fig8_extrapolation")
    if args.experiment == "fig3_learning_curves" and not args.timings_out:
        raise ConfigError("--timings-out: required for fig3_learning_curves")
    layout, mdp = _common.read_env(args.states, args.dynamics)
    q_star = _common.read_table_q(args.q_star, np.arange(layout.n_states), mdp.n_states, mdp.n_actions)

    if args.experiment == "fig5_rank":
        rows = experiments.fig5_cell(cfg, q_star, mdp, value)
    elif args.experiment == "fig6_sparsity":
        rows = experiments.fig6_cell(cfg, q_star, mdp, value)
    elif args.experiment == "fig7_interpolation":
        rows = experiments.fig7_cell(cfg, q_star, mdp, layout, value)
    elif args.experiment == "fig8_extrapolation":
        rows, picture = experiments.fig8_cell(cfg, q_star, mdp, layout, value)
        k, s, a = picture["q_hat"].shape
        g_idx, s_idx, a_idx = np.meshgrid(picture["goals"], np.arange(s), np.arange(a), indexing="ij")
        write_csv(
            args.values_out,
            pd.DataFrame(
                {
                    "seed": value,
                    "goal": g_idx.ravel(),
                    "state": s_idx.ravel(),
                    "action": a_idx.ravel(),
                    "value": picture["q_hat"].ravel(),
                }
            ),
        )
    else:
        rows, timings = experiments.fig3_cell(cfg, q_star, mdp, layout, value)
        write_csv(args.timings_out, pd.DataFrame(timings))
    write_csv(args.out, pd.DataFrame(rows))
    print(f"{args.experiment} cell {value}: {len(rows)} rows -> {args.out}")


if __name__ == "__main__":
    _common.run(main)
