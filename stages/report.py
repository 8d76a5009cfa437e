"""Collect an experiment's cells into results.csv and draw its figure (see experiments/dvc.yaml).

  python stages/report.py fig5_rank --root reports/experiments
  python stages/report.py fig11_bootstrap --root reports/experiments

Writes <root>/<folder>/results.csv and what the sweep's report draws beside it (its figure, and any table), where
the folder and the report are the sweep's (uvfa.experiments.registry.SWEEPS; the LavaWorld halves of Figs. 3 and 7
go to fig3_learning_curves/lavaworld/ and fig7_interpolation/lavaworld/). Only the cells of the list in
experiments/params.yaml now are collected. fig4_factors, fig2_embeddings and fig13_completion are single runs
(uvfa.experiments.registry.SINGLES) computed here (no cells); each builds its own world and ground truth, as the
cells do.
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

from pathlib import Path

from uvfa.core.errors import ConfigError
from uvfa.data.io import read_csvs, write_csv
from uvfa.experiments.registry import SINGLES, SWEEPS
from uvfa.pipeline.params import load_params, params_done

import _experiments
from _experiments import sweep_paths, sweep_values


def main() -> None:
    p = _common.parser(__doc__)
    p.set_defaults(params="experiments/params.yaml")
    p.add_argument("experiment", help=", ".join([*SWEEPS, *SINGLES]))
    p.add_argument("--root", required=True)
    args = p.parse_args()
    name = args.experiment
    if name not in SWEEPS and name not in SINGLES:
        raise ConfigError(f"experiment: unknown experiment {name!r}; known are {', '.join([*SWEEPS, *SINGLES])}")
    params = load_params(args.params, _experiments.SECTIONS)
    if name in SINGLES:
        cfg = params.config(name)
        params_done()
        out = Path(args.root) / name
        SINGLES[name].report(cfg, out)
        print(f"{name}: -> {out}")
        return
    sweep = SWEEPS[name]
    out = Path(args.root) / sweep.folder
    values = sweep_values(params, name)
    params_done()

    def cell_files(suffix: str) -> list[Path]:
        """The cell files of the sweep values listed now (the sweep's cell_file, as experiments/dvc.yaml names
        them), each with ``suffix`` before .csv."""
        return sweep_paths(values, name, sweep.cell_file, out / "cells", suffix)

    cells = cell_files("")
    results = read_csvs(cells)
    if sweep.with_extras is not None:
        results = sweep.with_extras(results, cell_files)
    order = list(dict.fromkeys(c for c in sweep.sort_by if c in results.columns))
    results = results.sort_values(order, kind="stable").reset_index(drop=True)
    write_csv(out / "results.csv", results)
    sweep.report(out, results, cell_files)
    print(f"{name}: {len(cells)} cells, {len(results)} rows -> {out / 'results.csv'}")


if __name__ == "__main__":
    _common.run(main)
