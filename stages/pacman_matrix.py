"""Stage pacman_matrix: M[t, g] = Q_g(s_t, a_t) of the training Horde over the logged transitions (Algorithm 1, lines 11-16).

Output: pacman/data/matrix/values.parquet, long form, one row per (t, pellet), ordered by t then
pellet: t, episode, cell, action, pellet, value. Pivot with
  pd.read_parquet(path).pivot(index="t", columns="pellet", values="value")
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np
import torch

from uvfa.core.errors import InputError
from uvfa.core.matrix import value_matrix
from uvfa.data import pacman_log
from uvfa.data.io import provenance, read_json, write_parquet
from uvfa.data.replay import load_replay
from uvfa.learn.pacman import demon_matrix, load_horde, load_tabular_horde
from uvfa.learn.pacman_config import SECTIONS, as_dict
from uvfa.models.networks import resolve_device
from uvfa.pipeline.params import load_params, params_done


def main() -> None:
    p = _common.parser(__doc__)
    p.set_defaults(params="pacman/params.yaml")
    p.add_argument("--log", required=True)
    p.add_argument("--model", required=True)
    p.add_argument("--model-config", required=True)
    p.add_argument("--out", required=True)
    args = p.parse_args()
    compute = load_params(args.params, SECTIONS).config("compute")
    params_done()
    device = resolve_device(compute.device, "compute.device")
    torch.set_num_threads(compute.threads)
    spec = read_json(args.model_config)
    try:
        pellets, mode = np.array(spec["pellets"], dtype=np.int64), str(spec["mode"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{args.model_config}: lacks pellets or mode (rerun pacman_horde)") from None
    if spec.get("demons", "neural") == "tabular":
        q = load_tabular_horde(args.model, len(pellets))  # (G, C, A)
        steps = pacman_log.read_index(args.log)
        matrix = value_matrix(q, steps.cell, steps.action).astype(np.float32)  # (T, G): Q_g(c_t, a_t)
    else:
        model = load_horde(args.model, mode, len(pellets), device)
        replay = load_replay(args.log)
        steps = replay.steps
        matrix = demon_matrix(model, replay.observe, steps.action)  # (T, G)
    n_t, n_g = matrix.shape
    meta = provenance("pacman_matrix", {"compute": as_dict(compute)}, [args.log, args.model, args.model_config])
    meta["shape"] = [n_t, n_g]
    meta["pivot"] = 'pd.read_parquet(path).pivot(index="t", columns="pellet", values="value")'
    write_parquet(
        args.out,
        {
            "t": np.repeat(steps.t, n_g),
            "episode": np.repeat(steps.episode, n_g),
            "cell": np.repeat(steps.cell, n_g),
            "action": np.repeat(steps.action, n_g),
            "pellet": np.tile(pellets, n_t),
            "value": matrix.reshape(-1),
        },
        {
            "t": "step index in the log",
            "episode": "episode of step t",
            "cell": "Pacman's legal cell in s_t",
            "action": "a_t (0 up, 1 right, 2 left, 3 down)",
            "pellet": "training pellet g",
            "value": "M[t, g] = Q_g(s_t, a_t) of pellet g's demon",
        },
        meta,
    )
    print(f"pacman_matrix: {n_t} x {n_g}, values in [{matrix.min():.3g}, {matrix.max():.3g}] -> {args.out}")


if __name__ == "__main__":
    _common.run(main)
