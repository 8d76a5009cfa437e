"""The one registry of the paper-figure experiments (experiments/dvc.yaml): a name -> what its protocol module
declares (uvfa.experiments.common.Sweep or Single), nothing else.

``SWEEPS``: the experiments run as a sweep of cells, each with its swept list, the type of one value, the cell
function, the extra outputs a cell writes and the report that draws its figure from the collected rows.
``SINGLES``: the single runs (no cells), each with its report. ``SECTIONS``: every section of
experiments/params.yaml and its config dataclass (an unknown one is refused), derived from the two. The cell stage
(stages/cell.py) and the report stage (stages/report.py) dispatch through these tables, so a new sweep is one
module that declares it and one entry here.
"""

from __future__ import annotations

from uvfa.experiments import (
    baselines,
    bootstrapping,
    completion,
    curves,
    extrapolation,
    factors,
    horde,
    interpolation,
    reachability,
    transfer,
)
from uvfa.experiments.common import CellResult, Single, Sweep

__all__ = ["EXTRA_OUTPUTS", "SECTIONS", "SINGLES", "SWEEPS", "CellResult", "Single", "Sweep"]

SWEEPS: dict[str, Sweep] = {
    "fig5_rank": completion.FIG5,
    "fig6_sparsity": completion.FIG6,
    "fig7_interpolation": interpolation.FIG7,
    "fig8_extrapolation": extrapolation.FIG8,
    "fig3_learning_curves": curves.FIG3,
    "lava_fig3_learning_curves": curves.LAVA_FIG3,
    "lava_fig7_interpolation": interpolation.LAVA_FIG7,
    "fig9_horde": horde.FIG9,
    "fig11_bootstrap": bootstrapping.FIG11,
    "fig12_transfer": transfer.FIG12,
    "fig12_bootstrap": transfer.FIG12_BOOTSTRAP,
    "figD_embeddings": reachability.FIGD,
    "baselines": baselines.BASELINES,
}

SINGLES: dict[str, Single] = {
    "fig4_factors": factors.FIG4,
    "fig2_embeddings": factors.FIG2,
    "fig13_completion": completion.FIG13,
}

#: every extra output name some sweep writes (the cell stage's ``--<name>-out`` options)
EXTRA_OUTPUTS: tuple[str, ...] = tuple(sorted({name for s in SWEEPS.values() for name in s.extras}))

SECTIONS: dict[str, type] = {name: entry.config for name, entry in {**SWEEPS, **SINGLES}.items()}
# one section a config, named as the config says
assert all(cfg.section == name for name, cfg in SECTIONS.items()), "a config's section is its registry name"
assert len(set(SECTIONS.values())) == len(SECTIONS), "one config per section"
