"""Collect the cells of an experiment that builds its own environment into results.csv and draw its figure.

  python stages/world_report.py fig11_bootstrap
writes reports/experiments/<name>/results.csv and <name>.png (the LavaWorld halves of Figs. 3 and 7
go to reports/experiments/fig3_learning_curves/lavaworld/ and .../fig7_interpolation/lavaworld/).
fig2_embeddings and fig13_completion are single runs computed here (no cells).
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

from pathlib import Path

import numpy as np
import pandas as pd

from uvfa.core.errors import ConfigError
from uvfa.data.io import write_csv, write_json
from uvfa.experiments import lavaworld as lava
from uvfa.plots import bootstrap as bootstrap_plots
from uvfa.plots import lavaworld as lava_plots

import _experiments
from _experiments import read_cells, sweep_paths, sweep_values

# name -> (folder under --root, cell file of one value); the sweep lists: _experiments.SWEEP_KEY
SWEEPS = {
    "lava_fig3_learning_curves": ("fig3_learning_curves/lavaworld", "{}.csv"),
    "lava_fig7_interpolation": ("fig7_interpolation/lavaworld", "samples_{}.csv"),
    "fig9_horde": ("fig9_horde", "b1_{}.csv"),
    "fig11_bootstrap": ("fig11_bootstrap", "fraction_{}.csv"),
    "fig12_transfer": ("fig12_transfer", "seed_{}.csv"),
    "figD_embeddings": ("figD_embeddings", "{}.csv"),
}
SINGLE = {"fig2_embeddings": lava.Fig2Config, "fig13_completion": lava.Fig13Config}


def cell_paths(values: list, name: str, cells_dir: Path, suffix: str = "") -> list[Path]:
    """The cell files of the sweep values listed now; a missing one is an InputError naming it."""
    return sweep_paths(values, name, SWEEPS[name][1], cells_dir, suffix)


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


def main() -> None:
    p = _common.parser(__doc__)
    p.set_defaults(params="experiments/params.yaml")
    p.add_argument("experiment", help=", ".join([*SWEEPS, *SINGLE]))
    p.add_argument("--root", required=True)
    args = p.parse_args()
    name = args.experiment
    params = _common.load_params(args.params, _experiments.SECTIONS)
    if name in SINGLE:
        cfg = params.config(name)
        _common.params_done()
        out = Path(args.root) / name
        return fig2(cfg, out) if name == "fig2_embeddings" else fig13(cfg, out)
    if name not in SWEEPS:
        raise ConfigError(f"experiment: unknown experiment {name!r}; known are {', '.join([*SWEEPS, *SINGLE])}")
    folder, _ = SWEEPS[name]
    out = Path(args.root) / folder
    values = sweep_values(params, name)
    _common.params_done()
    cells = cell_paths(values, name, out / "cells")
    results = read_cells(cells)
    order = [
        c for c in ("method", "run", "held_out_fraction", "samples", "b1", "seed", "step", "b3") if c in results.columns
    ]
    results = results.sort_values(order, kind="stable").reset_index(drop=True)
    write_csv(out / "results.csv", results)
    records = results.to_dict("records")
    stem = name.removeprefix("lava_")
    png = out / f"{stem}.png"
    if name == "lava_fig3_learning_curves":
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
    else:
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
    print(f"{name}: {len(cells)} cells, {len(results)} rows -> {out / 'results.csv'}")


if __name__ == "__main__":
    _common.run(main)
