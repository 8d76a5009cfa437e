"""One cell of an experiment that builds its own environment (LavaWorld, supplement D): rows as CSV.

  python stages/world_cell.py fig11_bootstrap --value 0.5 --out reports/experiments/fig11_bootstrap/cells/fraction_0.5.csv

These experiments need no pipeline artefact: each cell builds its world from a layout name,
its own ground truth and its own seeded history (see experiments/dvc.yaml). Extra outputs:
  lava_fig3_learning_curves  --timings-out  wall-clock seconds per curve point (kept out of the rows)
  fig12_transfer             --model-out    the pre-trained UVFA (state dict) the transfer run starts from
  figD_embeddings            --extras-out   the 2-D PCA projection of every seed's learned state embeddings
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np
import pandas as pd

from uvfa.core.errors import ConfigError
from uvfa.core.validate import check_int
from uvfa.data.io import write_csv
from uvfa.experiments import bootstrap as boot
from uvfa.experiments import lavaworld as lava
from uvfa.models.state import load_state, save_state

import _experiments

# name -> (config class, type of the sweep value)
CELLS = {
    "lava_fig3_learning_curves": (lava.LavaFig3Config, str),
    "lava_fig7_interpolation": (lava.LavaFig7Config, int),
    "fig9_horde": (lava.Fig9Config, int),
    "fig11_bootstrap": (boot.Fig11Config, float),
    "fig12_transfer": (boot.Fig12Config, int),
    "figD_embeddings": (boot.FigDConfig, str),
}
EXTRA = {"lava_fig3_learning_curves": "timings_out", "fig12_transfer": "model_out", "figD_embeddings": "extras_out"}


def main() -> None:
    p = _common.parser(__doc__)
    p.set_defaults(params="experiments/params.yaml")
    p.add_argument("experiment", help=", ".join(CELLS))
    p.add_argument("--value", required=True, help="the sweep value of this cell")
    p.add_argument("--out", required=True, help="CSV of the cell's rows")
    p.add_argument("--timings-out", help="lava_fig3_learning_curves: CSV of seconds per curve point")
    p.add_argument("--model-out", help="fig12_transfer: the pre-trained UVFA's state dict")
    p.add_argument("--extras-out", help="figD_embeddings: CSV of the embeddings' 2-D projection")
    args = p.parse_args()
    if args.experiment not in CELLS:
        raise ConfigError(f"experiment: unknown sweep {args.experiment!r}; known are {', '.join(CELLS)}")
    cls, kind = CELLS[args.experiment]
    extra = EXTRA.get(args.experiment)
    if extra and not getattr(args, extra):
        raise ConfigError(f"--{extra.replace('_', '-')}: required for {args.experiment}")
    cfg = _experiments.cell_config(_common.load_params(args.params, _experiments.SECTIONS), args.experiment)
    _common.params_done()
    try:
        value = kind(args.value)
    except ValueError:
        raise ConfigError(f"--value: must be a {kind.__name__}, got {args.value!r}") from None

    name = args.experiment
    if name == "lava_fig3_learning_curves":
        rows, timings = lava.lava_fig3_cell(cfg, value)
        write_csv(args.timings_out, pd.DataFrame(timings))
    elif name == "lava_fig7_interpolation":
        rows = lava.lava_fig7_cell(cfg, value)
    elif name == "fig9_horde":
        rows = lava.fig9_cell(cfg, value)
    elif name == "fig11_bootstrap":
        rows = boot.fig11_cell(cfg, value)
    elif name == "fig12_transfer":
        check_int("fig12_transfer.seeds", value, low=0)
        import torch

        torch.set_num_threads(1)
        env = boot.lava_env(cfg.layout, cfg.gamma)
        save_state(args.model_out, boot.fig12_pretrain(cfg, value, env))
        start = load_state(args.model_out)  # transfer starts from the saved file's exact weights
        rows = boot.fig12_continue(cfg, value, start, env) + boot.fig12_continue(cfg, value, None, env)
    else:
        rows, extras = boot.figD_cell(cfg, value)
        cells = np.asarray(extras["cells"])[:, -2:]
        proj = np.asarray(extras["projection"])  # (seeds, S, 2); empty if every seed diverged
        n_seeds = proj.shape[0] if proj.ndim == 3 else 0
        s = cells.shape[0]
        write_csv(
            args.extras_out,
            pd.DataFrame(
                {
                    "run": value,
                    "seed": np.repeat(np.arange(n_seeds), s),
                    "state": np.tile(np.arange(s), n_seeds),
                    "row": np.tile(cells[:, 0], n_seeds),
                    "col": np.tile(cells[:, 1], n_seeds),
                    "x": proj[..., 0].ravel() if n_seeds else [],
                    "y": proj[..., 1].ravel() if n_seeds else [],
                }
            ),
        )
    write_csv(args.out, pd.DataFrame(rows))
    print(f"{name} cell {value}: {len(rows)} rows -> {args.out}")


if __name__ == "__main__":
    _common.run(main)
