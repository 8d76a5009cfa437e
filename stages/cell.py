"""One cell of a sweep of experiments/dvc.yaml: its rows as CSV, and the extra outputs its sweep declares.

  python stages/cell.py fig5_rank --value 7 --out reports/experiments/fig5_rank/cells/rank_7.csv
  python stages/cell.py fig11_bootstrap --value 0.5 --out reports/experiments/fig11_bootstrap/cells/fraction_0.5.csv

Which sweeps exist, what each reads and writes: uvfa.experiments.registry.SWEEPS. Every cell builds its own world
(its section's env and layout_file) and ground truth, so it reads no pipeline artefact. Extra outputs (kept out of the rows, so the same params and seed give the same rows):
  fig8_extrapolation                               --values-out   learned Q of the figure's test goals
  fig3_learning_curves, lava_fig3_learning_curves  --timings-out  wall-clock seconds per curve point
  fig12_transfer, fig12_bootstrap                  --model-out    the pre-trained UVFA (state dict) transfer starts from
  figD_embeddings                                  --extras-out   2-D PCA projection of each seed's state embeddings
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import pandas as pd

from uvfa.core.errors import ConfigError
from uvfa.data.io import write_csv
from uvfa.experiments.registry import EXTRA_OUTPUTS, SWEEPS
from uvfa.models.state import save_state
from uvfa.pipeline.params import load_params, params_done

import _experiments


def main() -> None:
    p = _common.parser(__doc__)
    p.set_defaults(params="experiments/params.yaml")
    p.add_argument("experiment", help=", ".join(SWEEPS))
    p.add_argument("--value", required=True, help="the sweep value of this cell")
    p.add_argument("--out", required=True, help="CSV of the cell's rows")
    for name in EXTRA_OUTPUTS:
        p.add_argument(f"--{name}-out", help=f"the cell's '{name}' output, for the sweeps that write one")
    args = p.parse_args()
    sweep = SWEEPS.get(args.experiment)
    if sweep is None:
        raise ConfigError(f"experiment: unknown sweep {args.experiment!r}; known are {', '.join(SWEEPS)}")
    for name in sweep.extras:
        if not getattr(args, f"{name}_out"):
            raise ConfigError(f"--{name}-out: required for {args.experiment}")
    cfg = _experiments.cell_config(load_params(args.params, _experiments.SECTIONS), args.experiment)
    params_done()
    try:
        value = sweep.value(args.value)
    except ValueError:
        raise ConfigError(f"--value: must be a {sweep.value.__name__}, got {args.value!r}") from None
    result = sweep.run(cfg, value)
    for name in sweep.extras:
        out, extra = getattr(args, f"{name}_out"), result.extras[name]
        if isinstance(extra, pd.DataFrame):
            write_csv(out, extra)
        else:  # a state dict
            save_state(out, extra)
    write_csv(args.out, pd.DataFrame(result.rows))
    print(f"{args.experiment} cell {value}: {len(result.rows)} rows -> {args.out}")


if __name__ == "__main__":
    _common.run(main)
