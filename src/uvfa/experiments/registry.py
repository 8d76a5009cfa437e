"""The one registry of the paper-figure experiments (experiments/dvc.yaml).

``SECTIONS``: every section of experiments/params.yaml and its config dataclass (an unknown one is refused).
``SWEEPS``: the experiments run as a sweep of cells, each with its swept list, the type of one value, the cell
function and the extra outputs a cell writes. Every cell builds its own world (``env``, ``layout_file``).
The cell stage (stages/cell.py) and the report stages dispatch through this table, so a new sweep is one entry.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from uvfa.experiments import bootstrap as boot
from uvfa.experiments import completion, four_rooms
from uvfa.experiments import lavaworld as lava

__all__ = ["EXTRA_OUTPUTS", "SECTIONS", "SWEEPS", "WORLD_ORDER", "CellResult", "Sweep"]


@dataclass(frozen=True)
class CellResult:
    """A cell's rows (the cell CSV) and its extra outputs: name -> DataFrame (a CSV) or state dict (``model``)."""

    rows: list[dict]
    extras: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Sweep:
    """One sweep of experiments/dvc.yaml.

    config: the section's dataclass; key: the params list swept; value: the type of one item of it;
    run(cfg, value) -> CellResult;
    column: the rows' column that holds the swept value; cell_file: a cell's CSV name, ``{}`` the value;
    folder: under the report root; sort_by: the results' row order (the columns present, first to last);
    extras: the names of the extra outputs (``--<name>-out`` of the cell stage).
    """

    config: type
    key: str
    value: type
    run: Callable[[Any, Any], CellResult]
    column: str
    cell_file: str
    folder: str
    sort_by: tuple[str, ...]
    extras: tuple[str, ...] = ()


def _fig8(cfg, seed: int) -> CellResult:
    rows, values = four_rooms.fig8_cell(cfg, seed)
    return CellResult(rows, {"values": pd.DataFrame(values)})


def _fig3(cfg, method: str) -> CellResult:
    rows, timings = four_rooms.fig3_cell(cfg, method)
    return CellResult(rows, {"timings": pd.DataFrame(timings)})


def _lava_fig3(cfg, method: str) -> CellResult:
    rows, timings = lava.lava_fig3_cell(cfg, method)
    return CellResult(rows, {"timings": pd.DataFrame(timings)})


def _fig12(cfg, seed: int) -> CellResult:
    rows, saved = lava.fig12_cell(cfg, seed)
    return CellResult(rows, {"model": saved})


def _fig12_bootstrap(cfg, seed: int) -> CellResult:
    rows, saved = boot.fig12_run(cfg, seed)
    return CellResult(rows, {"model": saved})


def _figd(cfg, run: str) -> CellResult:
    rows, extras = boot.figD_cell(cfg, run)
    cells = np.asarray(extras["cells"])[:, -2:]
    proj = np.asarray(extras["projection"])  # (seeds, S, 2); empty if every seed diverged
    n_seeds = proj.shape[0] if proj.ndim == 3 else 0
    s = cells.shape[0]
    frame = pd.DataFrame(
        {
            "run": run,
            "seed": np.repeat(np.arange(n_seeds), s),
            "state": np.tile(np.arange(s), n_seeds),
            "row": np.tile(cells[:, 0], n_seeds),
            "col": np.tile(cells[:, 1], n_seeds),
            "x": proj[..., 0].ravel() if n_seeds else [],
            "y": proj[..., 1].ravel() if n_seeds else [],
        }
    )
    return CellResult(rows, {"extras": frame})


def _rows(fn: Callable) -> Callable[[Any, Any], CellResult]:
    """A cell whose function returns only rows: fn(cfg, value)."""
    return lambda cfg, v: CellResult(fn(cfg, v))


# the LavaWorld and supplement-D sweeps build their own world and share one row order
WORLD_ORDER = ("method", "run", "held_out_fraction", "samples", "b1", "seed", "step", "b3")


def _world(config, key, value, run, column, cell_file, folder, extras=()) -> Sweep:
    return Sweep(config, key, value, run, column, cell_file, folder, WORLD_ORDER, extras)


SWEEPS: dict[str, Sweep] = {
    # the tabular completion sweeps (envs, layout_file)
    "fig5_rank": Sweep(
        completion.Fig5Config,
        "ranks",
        int,
        _rows(completion.fig5_cell),
        "rank",
        "rank_{}.csv",
        "fig5_rank",
        ("env", "form", "rank", "method", "seed"),
    ),
    "fig6_sparsity": Sweep(
        completion.Fig6Config,
        "sparsities",
        float,
        _rows(completion.fig6_cell),
        "sparsity",
        "sparsity_{}.csv",
        "fig6_sparsity",
        ("env", "form", "sparsity", "method", "seed"),
    ),
    # the neural four-rooms sweeps build their own world (env, layout_file; default the paper's four-rooms)
    "fig7_interpolation": Sweep(
        four_rooms.Fig7Config,
        "archs",
        str,
        _rows(four_rooms.fig7_cell),
        "arch",
        "{}.csv",
        "fig7_interpolation",
        ("arch", "form", "samples", "seed"),
    ),
    "fig8_extrapolation": Sweep(
        four_rooms.Fig8Config,
        "seeds",
        int,
        _fig8,
        "seed",
        "seed_{}.csv",
        "fig8_extrapolation",
        ("form", "features", "fine_tune", "seed"),
        ("values",),
    ),
    "fig3_learning_curves": Sweep(
        four_rooms.Fig3Config,
        "methods",
        str,
        _fig3,
        "method",
        "{}.csv",
        "fig3_learning_curves",
        ("method", "form", "seed", "step"),
        ("timings",),
    ),
    "lava_fig3_learning_curves": Sweep(
        lava.LavaFig3Config,
        "methods",
        str,
        _lava_fig3,
        "method",
        "{}.csv",
        "fig3_learning_curves/lavaworld",
        ("method", "form", "seed", "step"),
        ("timings",),
    ),
    "lava_fig7_interpolation": Sweep(
        lava.LavaFig7Config,
        "samples",
        int,
        _rows(lava.lava_fig7_cell),
        "samples",
        "samples_{}.csv",
        "fig7_interpolation/lavaworld",
        ("samples", "form", "arch", "seed"),
    ),
    "fig9_horde": _world(lava.Fig9Config, "b1", int, _rows(lava.fig9_cell), "b1", "b1_{}.csv", "fig9_horde"),
    "fig11_bootstrap": _world(
        boot.Fig11Config,
        "held_out_fractions",
        float,
        _rows(boot.fig11_cell),
        "held_out_fraction",
        "fraction_{}.csv",
        "fig11_bootstrap",
    ),
    "fig12_transfer": _world(
        lava.Fig12Config, "seeds", int, _fig12, "seed", "seed_{}.csv", "fig12_transfer", ("model",)
    ),
    "fig12_bootstrap": _world(
        boot.Fig12BootstrapConfig, "seeds", int, _fig12_bootstrap, "seed", "seed_{}.csv", "fig12_bootstrap", ("model",)
    ),
    "figD_embeddings": _world(boot.FigDConfig, "runs", str, _figd, "run", "{}.csv", "figD_embeddings", ("extras",)),
}

#: every extra output name some sweep writes (the cell stage's ``--<name>-out`` options)
EXTRA_OUTPUTS: tuple[str, ...] = tuple(sorted({name for s in SWEEPS.values() for name in s.extras}))

SECTIONS: dict[str, type] = {
    **completion.EXPERIMENTS,
    **four_rooms.EXPERIMENTS,
    "lava_fig3_learning_curves": lava.LavaFig3Config,
    "lava_fig7_interpolation": lava.LavaFig7Config,
    "fig9_horde": lava.Fig9Config,
    "fig12_transfer": lava.Fig12Config,
    "fig2_embeddings": lava.Fig2Config,
    "fig13_completion": lava.Fig13Config,
    **boot.EXPERIMENTS,
}
assert all(SECTIONS[name] is s.config for name, s in SWEEPS.items())  # one config per section
