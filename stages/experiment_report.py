"""Collect an experiment's cells into results.csv and draw its figure (see experiments/dvc.yaml).

  python stages/experiment_report.py fig5_rank
writes reports/experiments/<name>/results.csv and reports/experiments/<name>/<name>.png.
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

from pathlib import Path

import pandas as pd

from uvfa.core.errors import ConfigError
from uvfa.data.io import write_csv
from uvfa.plots import four_rooms as experiment_plots

import _experiments
from _experiments import read_cells, sweep_paths, sweep_values

SWEEPS = {
    "fig5_rank": "rank",
    "fig6_sparsity": "sparsity",
    "fig7_interpolation": "samples",
    "fig8_extrapolation": "seed",
    "fig3_learning_curves": "method",
}
SINGLE = ("fig4_factors",)
# the cell file of one value of each sweep (named as experiments/dvc.yaml names it); only the cells
# of the list in experiments/params.yaml now are collected
CELL_FILES = {
    "fig5_rank": "rank_{}.csv",
    "fig6_sparsity": "sparsity_{}.csv",
    "fig7_interpolation": "samples_{}.csv",
    "fig8_extrapolation": "seed_{}.csv",
    "fig3_learning_curves": "{}.csv",
}


def cell_paths(values: list, experiment: str, cells_dir: Path, suffix: str = "") -> list[Path]:
    """The cell files of the sweep values listed now (see CELL_FILES)."""
    return sweep_paths(values, experiment, CELL_FILES[experiment], cells_dir, suffix)


def fig8(args, out: Path, results: pd.DataFrame) -> None:
    import numpy as np

    from uvfa.data.io import write_json
    from uvfa.plots.pipeline import value_maps

    test = results["policy_quality_test"].to_numpy()
    summary = {
        "seeds": int(len(test)),
        "policy_quality_test_mean": float(test.mean()),
        "policy_quality_test_std": float(test.std(ddof=1)) if len(test) > 1 else 0.0,
        "policy_quality_train_mean": float(results["policy_quality_train"].mean()),
        "mse_test_mean": float(results["mse_test"].mean()),
        "mse_train_mean": float(results["mse_train"].mean()),
        "paper": "policy quality 24% +- 8% on the test room",
    }
    write_json(out / "summary.json", summary)
    first = int(results["seed"].min())
    values = read_cells([out / "cells" / f"seed_{first}_values.csv"])
    layout, mdp = _common.read_env(args.states, args.dynamics)
    goals = np.unique(values["goal"].to_numpy())
    q_hat = np.zeros((len(goals), mdp.n_states, mdp.n_actions))
    gi = np.searchsorted(goals, values["goal"].to_numpy())
    q_hat[gi, values["state"].to_numpy(), values["action"].to_numpy()] = values["value"].to_numpy()
    q_star = _common.read_table_q(args.q_star, goals, mdp.n_states, mdp.n_actions)
    value_maps(
        out / "fig8_extrapolation.png",
        layout,
        goals,
        q_hat,
        q_star,
        f"Test goals in the held-out room (seed {first}): UVFA (top) vs ground truth (bottom)\n"
        f"test policy quality {summary['policy_quality_test_mean']:.2f} +- {summary['policy_quality_test_std']:.2f} "
        f"over {summary['seeds']} seeds",
    )


def fig4(args, out: Path) -> None:
    import numpy as np

    from uvfa.experiments import four_rooms as experiments

    cfg = _common.load_params(args.params, _experiments.SECTIONS).config("fig4_factors")
    _common.params_done()
    layout, mdp = _common.read_env(args.states, args.dynamics)
    q_star = _common.read_table_q(args.q_star, np.arange(layout.n_states), mdp.n_states, mdp.n_actions)
    if cfg.rank > layout.n_states:
        raise ConfigError(f"fig4_factors.rank: must lie in [1, {layout.n_states}], got {cfg.rank}")
    res = experiments.fig4_factors(cfg, q_star, layout)
    k, s = res["v_star"].shape
    rows = pd.DataFrame(
        {
            "goal": np.repeat(res["goals"], s),
            "state": np.tile(np.arange(s), k),
            "row": np.tile(layout.cells[:, 0], k),
            "col": np.tile(layout.cells[:, 1], k),
            "v_star": res["v_star"].ravel(),
            "v_rank": res["v_rank"].ravel(),
            "rank": cfg.rank,
        }
    )
    write_csv(out / "results.csv", rows)
    factors = pd.DataFrame(
        {
            "state": np.arange(s),
            "row": layout.cells[:, 0],
            "col": layout.cells[:, 1],
            **{f"e{d}": res["factors"][:, d] for d in range(cfg.rank)},
        }
    )
    write_csv(out / "factors.csv", factors)
    experiment_plots.factor_maps(
        out / "fig4_factors.png", layout, res["goals"], res["v_star"], res["v_rank"], res["factors"]
    )
    print(f"fig4_factors: rank {cfg.rank}, goals {res['goals'].tolist()} -> {out}")


def main() -> None:
    p = _common.parser(__doc__)
    p.set_defaults(params="experiments/params.yaml")
    p.add_argument("experiment", help=", ".join([*SWEEPS, *SINGLE]))
    p.add_argument("--root", required=True)
    p.add_argument("--states", help="fig4_factors, fig8_extrapolation: the truth stage's tables")
    p.add_argument("--dynamics")
    p.add_argument("--q-star")
    args = p.parse_args()
    out = Path(args.root) / args.experiment
    if args.experiment in ("fig4_factors", "fig8_extrapolation") and not (
        args.states and args.dynamics and args.q_star
    ):
        raise ConfigError(f"--states, --dynamics, --q-star: required for {args.experiment}")
    if args.experiment in SINGLE:
        return fig4(args, out)
    if args.experiment not in SWEEPS:
        raise ConfigError(
            f"experiment: unknown experiment {args.experiment!r}; known are {', '.join([*SWEEPS, *SINGLE])}"
        )
    values = sweep_values(_common.load_params(args.params, _experiments.SECTIONS), args.experiment)
    _common.params_done()
    cells = cell_paths(values, args.experiment, out / "cells")
    key = SWEEPS[args.experiment]
    results = read_cells(cells)
    order = [c for c in (key, "method", "seed", "step") if c in results.columns]
    results = results.sort_values(list(dict.fromkeys(order)), kind="stable").reset_index(drop=True)
    write_csv(out / "results.csv", results)
    png = out / f"{args.experiment}.png"
    if args.experiment in ("fig5_rank", "fig6_sparsity"):
        experiment_plots.completion_sweep(png, results, key)
    elif args.experiment == "fig7_interpolation":
        experiment_plots.interpolation(png, results)
    elif args.experiment == "fig8_extrapolation":
        fig8(args, out, results)
    else:
        timings = read_cells(cell_paths(values, args.experiment, out / "cells", suffix="_timings"))
        write_csv(out / "timings.csv", timings.sort_values(["method", "seed", "step"], kind="stable"))
        experiment_plots.learning_curves(png, results, timings)
    print(f"{args.experiment}: {len(cells)} cells, {len(results)} rows -> {out / 'results.csv'}")


if __name__ == "__main__":
    _common.run(main)
