"""Collect an experiment's cells into results.csv and draw its figure (see experiments/dvc.yaml).

  python stages/report.py fig5_rank --root reports/experiments --states ... --dynamics ... --q-star ...
  python stages/report.py fig11_bootstrap --root reports/experiments

Writes <root>/<folder>/results.csv and <folder>/<name>.png, where the folder is the sweep's
(uvfa.experiments.registry.SWEEPS; the LavaWorld halves of Figs. 3 and 7 go to
fig3_learning_curves/lavaworld/ and fig7_interpolation/lavaworld/). Only the cells of the list in
experiments/params.yaml now are collected. fig4_factors, fig2_embeddings and fig13_completion are single
runs computed here (no cells); fig4_factors and fig8_extrapolation read the root pipeline's truth tables.
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

from pathlib import Path

import numpy as np
import pandas as pd

from uvfa.core.errors import ConfigError
from uvfa.data.io import write_csv, write_json
from uvfa.experiments import four_rooms as experiments
from uvfa.experiments import lavaworld as lava
from uvfa.experiments.registry import SWEEPS
from uvfa.plots import bootstrap as bootstrap_plots
from uvfa.plots import four_rooms as experiment_plots
from uvfa.plots import lavaworld as lava_plots
from uvfa.plots.pipeline import value_maps

import _experiments
from _experiments import read_cells, sweep_paths, sweep_values

SINGLE = ("fig4_factors", "fig2_embeddings", "fig13_completion")
TRUTH = ("fig4_factors", "fig8_extrapolation")  # read the truth stage's tables


def cell_paths(values: list, experiment: str, cells_dir: Path, suffix: str = "") -> list[Path]:
    """The cell files of the sweep values listed now (the sweep's cell_file, as experiments/dvc.yaml names them)."""
    return sweep_paths(values, experiment, SWEEPS[experiment].cell_file, cells_dir, suffix)


def fig8(args, out: Path, results: pd.DataFrame) -> None:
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


def fig4(cfg, args, out: Path) -> None:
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


def fig2(cfg, out: Path) -> None:
    res = lava.fig2_embeddings(cfg)
    cells = np.asarray(res["cells"])
    s = len(cells)
    write_csv(
        out / "results.csv",
        pd.DataFrame(
            {
                "state": np.arange(s),
                "room": cells[:, 0],
                "row": cells[:, 1],
                "col": cells[:, 2],
                "lava": res["lava"],
                "state_x": res["state_xy"][:, 0],
                "state_y": res["state_xy"][:, 1],
                "goal_x": res["goal_xy"][:, 0],
                "goal_y": res["goal_xy"][:, 1],
                **{f"phi{d}": res["phi_hat"][:, d] for d in range(res["phi_hat"].shape[1])},
                **{f"psi{d}": res["psi_hat"][:, d] for d in range(res["psi_hat"].shape[1])},
            }
        ),
    )
    lava_plots.fig2(out / "fig2_embeddings.png", res)
    print(f"fig2_embeddings: {s} states, rank {cfg.rank} -> {out}")


def fig13(cfg, out: Path) -> None:
    res = lava.fig13_completion(cfg)
    n_rows, n_goals = res["matrix"].shape
    write_csv(
        out / "results.csv",
        pd.DataFrame(
            {
                "row": np.repeat(np.arange(n_rows), n_goals),
                "goal": np.tile(np.arange(n_goals), n_rows),
                "value": res["matrix"].ravel(),
                "observed": res["mask"].ravel(),
                "reconstruction": res["reconstruction"].ravel(),
            }
        ),
    )
    write_json(
        out / "summary.json",
        {k: res[k] for k in ("mse_hidden", "mse_observed", "policy_quality")}
        | {"rank": cfg.rank, "sparsity": cfg.sparsity, "method": cfg.method, "iterations": cfg.iterations},
    )
    lava_plots.fig13(out / "fig13_completion.png", res)
    print(f"fig13_completion: hidden MSE {res['mse_hidden']:.4g}, policy quality {res['policy_quality']:.3f} -> {out}")


def figure(name: str, args, out: Path, values: list, results: pd.DataFrame) -> None:
    """The figure (and any table beside it) of sweep ``name`` from its collected ``results``."""
    png = out / f"{name.removeprefix('lava_')}.png"
    records = results.to_dict("records")
    if name in ("fig5_rank", "fig6_sparsity"):
        experiment_plots.completion_sweep(png, results, SWEEPS[name].column)
    elif name == "fig7_interpolation":
        experiment_plots.interpolation(png, results)
    elif name == "fig8_extrapolation":
        fig8(args, out, results)
    elif name == "fig3_learning_curves":
        timings = read_cells(cell_paths(values, name, out / "cells", suffix="_timings"))
        write_csv(out / "timings.csv", timings.sort_values(["method", "seed", "step"], kind="stable"))
        experiment_plots.learning_curves(png, results, timings)
    elif name == "lava_fig3_learning_curves":
        timings = read_cells(cell_paths(values, name, out / "cells", suffix="_timings"))
        write_csv(out / "timings.csv", timings)
        lava_plots.fig3(png, results, timings)
    elif name == "lava_fig7_interpolation":
        lava_plots.fig7(png, results)
    elif name == "fig9_horde":
        lava_plots.fig9(png, results)
    elif name == "fig11_bootstrap":
        bootstrap_plots.fig11(png, records)
    elif name == "fig12_transfer":
        bootstrap_plots.fig12(png, records)
    else:  # figD_embeddings
        bootstrap_plots.figD_curves(png, records)
        projections = read_cells(cell_paths(values, name, out / "cells", suffix="_projection"))
        write_csv(out / "projection.csv", projections)
        grid = projections[projections["run"].str.startswith("open_grid")]
        pick = grid if len(grid) else projections
        if len(pick):
            first = pick[(pick["run"] == pick["run"].iloc[0]) & (pick["seed"] == pick["seed"].min())]
            bootstrap_plots.figD_projection(
                out / "figD_projection.png",
                first[["row", "col"]].to_numpy(),
                first[["x", "y"]].to_numpy(),
                title=f"{first['run'].iloc[0]}, seed {int(first['seed'].iloc[0])}: PCA of the learned state embeddings",
            )


def main() -> None:
    p = _common.parser(__doc__)
    p.set_defaults(params="experiments/params.yaml")
    p.add_argument("experiment", help=", ".join([*SWEEPS, *SINGLE]))
    p.add_argument("--root", required=True)
    p.add_argument("--states", help="fig4_factors, fig8_extrapolation: the truth stage's tables")
    p.add_argument("--dynamics")
    p.add_argument("--q-star")
    args = p.parse_args()
    name = args.experiment
    if name not in SWEEPS and name not in SINGLE:
        raise ConfigError(f"experiment: unknown experiment {name!r}; known are {', '.join([*SWEEPS, *SINGLE])}")
    if name in TRUTH and not (args.states and args.dynamics and args.q_star):
        raise ConfigError(f"--states, --dynamics, --q-star: required for {name}")
    params = _common.load_params(args.params, _experiments.SECTIONS)
    if name in SINGLE:
        cfg = params.config(name)
        _common.params_done()
        out = Path(args.root) / name
        if name == "fig4_factors":
            return fig4(cfg, args, out)
        return fig2(cfg, out) if name == "fig2_embeddings" else fig13(cfg, out)
    sweep = SWEEPS[name]
    out = Path(args.root) / sweep.folder
    values = sweep_values(params, name)
    _common.params_done()
    cells = cell_paths(values, name, out / "cells")
    results = read_cells(cells)
    order = list(dict.fromkeys(c for c in sweep.sort_by if c in results.columns))
    results = results.sort_values(order, kind="stable").reset_index(drop=True)
    write_csv(out / "results.csv", results)
    figure(name, args, out, values, results)
    print(f"{name}: {len(cells)} cells, {len(results)} rows -> {out / 'results.csv'}")


if __name__ == "__main__":
    _common.run(main)
