"""Collect an experiment's cells into results.csv and draw its figure (see experiments/dvc.yaml).

  python stages/report.py fig5_rank --root reports/experiments
  python stages/report.py fig11_bootstrap --root reports/experiments

Writes <root>/<folder>/results.csv and <folder>/<name>.png, where the folder is the sweep's
(uvfa.experiments.registry.SWEEPS; the LavaWorld halves of Figs. 3 and 7 go to
fig3_learning_curves/lavaworld/ and fig7_interpolation/lavaworld/). Only the cells of the list in
experiments/params.yaml now are collected. fig4_factors, fig2_embeddings and fig13_completion are single
runs computed here (no cells); each builds its own world and ground truth, as the cells do.
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

from pathlib import Path
from types import SimpleNamespace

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


def cell_paths(values: list, experiment: str, cells_dir: Path, suffix: str = "") -> list[Path]:
    """The cell files of the sweep values listed now (the sweep's cell_file, as experiments/dvc.yaml names them)."""
    return sweep_paths(values, experiment, SWEEPS[experiment].cell_file, cells_dir, suffix)


def fig8(out: Path, results: pd.DataFrame) -> None:
    """summary.json (per form, features and fine-tuning budget; the top-level keys for the setting drawn), the
    value maps of the first seed's first setting (its cell's values table carries the map and Q*) and the
    policy-quality bars with the floors."""
    first = int(results["seed"].min())
    values = read_cells([out / "cells" / f"seed_{first}_values.csv"])
    drawn = values.iloc[0][["form", "features", "fine_tune"]].to_dict()
    settings = []
    for (form, features, fine_tune), frame in results.groupby(["form", "features", "fine_tune"], sort=True):
        test = frame["policy_quality_test"].to_numpy()
        entry = {"form": form, "features": features, "fine_tune": int(fine_tune), "seeds": int(len(test))}
        entry["policy_quality_test_mean"] = float(test.mean())
        entry["policy_quality_test_std"] = float(test.std(ddof=1)) if len(test) > 1 else 0.0
        for col in ("policy_quality_train", "mse_test", "mse_train"):
            entry[f"{col}_mean"] = float(frame[col].mean())
        for col in [c for c in frame.columns if c.startswith("floor_") and c.endswith("_test")]:
            entry[f"{col}_mean"] = float(frame[col].mean()) if frame[col].notna().any() else None
        settings.append(entry)
    key = (drawn["form"], drawn["features"], int(drawn["fine_tune"]))
    head = next(e for e in settings if (e["form"], e["features"], e["fine_tune"]) == key)
    summary = {**head, "settings": settings, "paper": "policy quality 24% +- 8% on the test room"}
    write_json(out / "summary.json", summary)
    pick = values[(values["form"] == drawn["form"]) & (values["features"] == drawn["features"])]
    pick = pick[pick["fine_tune"] == drawn["fine_tune"]]
    goals = np.unique(pick["goal"].to_numpy())
    states = pick.drop_duplicates("state").sort_values("state")
    cells = states[["row", "col"]].to_numpy()
    walls = np.ones((cells[:, 0].max() + 2, cells[:, 1].max() + 2), dtype=bool)  # off the state cells
    walls[cells[:, 0], cells[:, 1]] = False
    grid = SimpleNamespace(walls=walls, cells=cells, n_states=len(cells))
    n_actions = int(pick["action"].max()) + 1
    shape = (len(goals), len(cells), n_actions)
    gi = np.searchsorted(goals, pick["goal"].to_numpy())
    q_hat, q_star = np.zeros(shape), np.zeros(shape)
    where = (gi, pick["state"].to_numpy(), pick["action"].to_numpy())
    q_hat[where], q_star[where] = pick["value"].to_numpy(), pick["q_star"].to_numpy()
    acted = " (one-step lookahead of V)" if drawn["form"] == "V" else ""
    value_maps(
        out / "fig8_extrapolation.png",
        grid,
        goals,
        q_hat,
        q_star,
        f"Test goals in the held-out room: UVFA (top) vs ground truth (bottom)\nseed {first}, {drawn['form']} form{acted},\n"
        f"{drawn['features']} features, fine-tune {int(drawn['fine_tune'])}; "
        f"test policy quality {head['policy_quality_test_mean']:.2f} +- {head['policy_quality_test_std']:.2f} "
        f"over {head['seeds']} seeds",
    )
    experiment_plots.extrapolation_quality(out / "fig8_policy_quality.png", results)


def fig4(cfg, out: Path) -> None:
    res = experiments.fig4_factors(cfg)
    layout = res["map"]
    k, s = res["v_star"].shape
    cells = layout.cells[layout.point_of_state]  # each state's cell on the map (a gym world: several a cell)
    rows = pd.DataFrame(
        {
            "goal": np.repeat(res["goals"], s),
            "state": np.tile(np.arange(s), k),
            "row": np.tile(cells[:, 0], k),
            "col": np.tile(cells[:, 1], k),
            "v_star": res["v_star"].ravel(),
            "v_rank": res["v_rank"].ravel(),
            "rank": cfg.rank,
        }
    )
    write_csv(out / "results.csv", rows)
    factors = pd.DataFrame(
        {
            "state": np.arange(s),
            "row": cells[:, 0],
            "col": cells[:, 1],
            **{f"e{d}": res["factors"][:, d] for d in range(cfg.rank)},
        }
    )
    write_csv(out / "factors.csv", factors)
    goals, v_star, v_rank, phi = res["goals"], res["v_star"], res["v_rank"], res["factors"]
    if not layout.moves:  # several states a cell: each cell's mean over its states, the goal at its cell
        goals, v_star, v_rank = layout.point_of_goal[goals], layout.project(v_star), layout.project(v_rank)
        phi = layout.project(phi.T).T
    experiment_plots.factor_maps(out / "fig4_factors.png", layout, goals, v_star, v_rank, phi)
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
    row = np.repeat(np.arange(n_rows), n_goals)
    per_state = res["n_actions"] if res["form"] == "Q" else 1  # Q rows are s * A + a
    write_csv(
        out / "results.csv",
        pd.DataFrame(
            {
                "form": res["form"],
                "row": row,
                "state": row // per_state,
                "action": row % per_state if res["form"] == "Q" else -1,  # -1: a V row has no action
                "goal": np.tile(res["goals"], n_rows),  # the goal's state index
                "value": res["matrix"].ravel(),
                "observed": res["mask"].ravel(),
                "reconstruction": res["reconstruction"].ravel(),
            }
        ),
    )
    write_json(
        out / "summary.json",
        {k: res[k] for k in ("mse_hidden", "mse_observed", "mse_all", "mse_q_all", "policy_quality")}
        | res["floors"]
        | {k: getattr(cfg, k) for k in ("env", "form", "lava_goals", "rank", "sparsity", "method", "iterations")}
        | {"ridge": cfg.ridge, "steps": cfg.steps, "goals": int(n_goals)},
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
        fig8(out, results)
    elif name == "fig3_learning_curves":
        timings = read_cells(cell_paths(values, name, out / "cells", suffix="_timings"))
        order = [c for c in ("method", "form", "seed", "step") if c in timings.columns]
        write_csv(out / "timings.csv", timings.sort_values(order, kind="stable"))
        experiment_plots.learning_curves(png, results, timings)
    elif name == "lava_fig3_learning_curves":
        timings = read_cells(cell_paths(values, name, out / "cells", suffix="_timings"))
        write_csv(out / "timings.csv", timings.sort_values(["method", "form", "seed", "step"], kind="stable"))
        lava_plots.fig3(png, results, timings)
    elif name == "lava_fig7_interpolation":
        lava_plots.fig7(png, results)
    elif name == "fig9_horde":
        lava_plots.fig9(png, results)
    elif name == "fig11_bootstrap":
        bootstrap_plots.fig11(png, records)
    elif name in ("fig12_transfer", "fig12_bootstrap"):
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
    args = p.parse_args()
    name = args.experiment
    if name not in SWEEPS and name not in SINGLE:
        raise ConfigError(f"experiment: unknown experiment {name!r}; known are {', '.join([*SWEEPS, *SINGLE])}")
    params = _common.load_params(args.params, _experiments.SECTIONS)
    if name in SINGLE:
        cfg = params.config(name)
        _common.params_done()
        out = Path(args.root) / name
        if name == "fig4_factors":
            return fig4(cfg, out)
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
