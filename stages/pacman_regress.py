"""Stage pacman_regress: psi(g) over pellet positions and phi(s, a) over Pacman's maze cell (Algorithm 1, lines 18-24; supplement C).

psi: MLP of regress.layers hidden layers of regress.hidden ReLU on the pellet's normalised (x, y)
(supplement C: 4 x 100, 10,000 minibatches of 20, Adam lr 0.001). phi (regress.phi): tabular
over (legal cell, action), the exact least-squares fit (the mean of phi_hat per pair), or conv
(the DQN torso over the logged frames, regress.phi_*).

Outputs:
  pacman/models/uvfa.pt                    state dict: psi.<...> (uvfa.models.pacman.PsiMLP) and phi_table (C, A, n)
                                           (tabular) or phi.<...> (uvfa.learn.pacman.conv_phi, a ConvPhi)
  pacman/models/uvfa.json                  architecture and settings
  reports/pacman/regress.json              final losses, reconstruction of M by the UVFA (DVC metric)
  reports/pacman/regress/psi_loss.csv      step, loss (DVC plot)
  reports/pacman/regress/phi_loss.csv      step, loss (tabular: one row, step 0, the exact fit's MSE)
  reports/pacman/figures/regress_loss.png
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np
import pandas as pd
import torch

from uvfa.core.errors import InputError
from uvfa.data.io import read_parquet, write_csv, write_json
from uvfa.data.replay import load_replay
from uvfa.data.tables import check_indices
from uvfa.envs import ms_pacman as mp
from uvfa.learn.pacman import fit_conv_phi, fit_psi, tabular_phi
from uvfa.learn.pacman_config import SECTIONS, as_dict
from uvfa.models.networks import resolve_device
from uvfa.models.state import save_state
from uvfa.pipeline.params import load_params, params_done
from uvfa.plots.pipeline import loss_curve


def embedding_columns(frame: pd.DataFrame, path: str) -> list[str]:
    cols = sorted((c for c in frame.columns if c.startswith("e") and c[1:].isdigit()), key=lambda c: int(c[1:]))
    if not cols or cols != [f"e{i}" for i in range(len(cols))]:
        raise InputError(f"{path}: expected embedding columns e0..e{{n-1}}, found {list(frame.columns)}")
    return cols


def main() -> None:
    p = _common.parser(__doc__)
    p.set_defaults(params="pacman/params.yaml")
    p.add_argument("--state-embeddings", required=True)
    p.add_argument("--goal-embeddings", required=True)
    p.add_argument("--log", required=True)
    p.add_argument("--model", required=True)
    p.add_argument("--model-config", required=True)
    p.add_argument("--metrics", required=True)
    p.add_argument("--psi-loss", required=True)
    p.add_argument("--phi-loss", required=True)
    p.add_argument("--loss-figure", required=True)
    args = p.parse_args()
    params = load_params(args.params, SECTIONS)
    cfg = params.config("regress")
    compute = params.config("compute")
    params_done()
    device = resolve_device(compute.device, "compute.device")

    phi_frame = read_parquet(args.state_embeddings, None)
    psi_frame = read_parquet(args.goal_embeddings, None)
    e_cols = embedding_columns(phi_frame, args.state_embeddings)
    if embedding_columns(psi_frame, args.goal_embeddings) != e_cols:
        raise InputError(f"{args.goal_embeddings}: rank differs from {args.state_embeddings}")
    for path, frame, keys in (
        (args.state_embeddings, phi_frame, ["t", "cell", "action"]),
        (args.goal_embeddings, psi_frame, ["pellet"]),
    ):
        if any(k not in frame.columns for k in keys):
            raise InputError(f"{path}: missing column(s) {', '.join(k for k in keys if k not in frame.columns)}")
    rank = len(e_cols)
    n_cells = len(mp.legal_cells())
    pellets = psi_frame["pellet"].to_numpy()
    cell, action = phi_frame["cell"].to_numpy(), phi_frame["action"].to_numpy()
    check_indices(pellets, mp.N_PELLETS, "pellets", args.goal_embeddings, "the 150 pellets")
    check_indices(cell, n_cells, "cells", args.state_embeddings, "the legal cells")
    check_indices(action, 4, "actions", args.state_embeddings, "the 4 actions")
    phi_hat = phi_frame[e_cols].to_numpy(np.float64)
    psi_hat = psi_frame[e_cols].to_numpy(np.float64)

    generator = torch.Generator().manual_seed(cfg.seed)
    torch.set_num_threads(1)  # minibatches of 20 through 100-wide MLPs: threads cost more than they give
    psi, psi_curve = fit_psi(mp.pellet_features()[pellets], psi_hat, cfg, generator)
    state = {f"psi.{k}": v for k, v in psi.state_dict().items()}
    if cfg.phi == "tabular":
        table, counts = tabular_phi(cell, action, phi_hat, n_cells)
        phi_fit = table[cell, action]
        phi_curve = (np.array([0]), np.array([float(np.mean((phi_fit - phi_hat) ** 2))]))
        state["phi_table"] = torch.from_numpy(table)
        extra = {"visited_cell_actions": int((counts > 0).sum()), "cell_actions": int(counts.size)}
    else:
        torch.set_num_threads(compute.threads)
        replay = load_replay(args.log)
        if not np.array_equal(replay.steps.t, phi_frame["t"].to_numpy()):
            raise InputError(f"{args.state_embeddings}: its steps t do not match those of {args.log}")
        phi, curve = fit_conv_phi(replay.observe, action, phi_hat, cfg, generator, device)
        phi_curve = (curve.step, curve.loss)
        with torch.no_grad():
            phi_fit = np.concatenate(
                [
                    phi(
                        replay.observe(np.arange(i, min(i + 256, len(cell)))).to(device),
                        torch.as_tensor(action[i : i + 256]).to(device),
                    )
                    .cpu()
                    .double()
                    .numpy()
                    for i in range(0, len(cell), 256)
                ]
            )
        state.update({f"phi.{k}": v for k, v in phi.state_dict().items()})
        extra = {}
    with torch.no_grad():
        psi_fit = psi(torch.as_tensor(mp.pellet_features()[pellets], dtype=torch.float32)).double().numpy()
    m_hat = phi_hat @ psi_hat.T  # the rank-n SVD reconstruction of M
    m_uvfa = phi_fit @ psi_fit.T  # the UVFA at the same (s_t, a_t) and training pellets
    save_state(args.model, state)
    write_json(
        args.model_config,
        {
            # the name the uvfa.json outputs have always recorded (PsiMLP is now uvfa.models.pacman's): kept, so that
            # the output's bytes do not change with where the code lives
            "class": "uvfa.experiments.pacman: Q(s, a, g) = phi(s, a) . PsiMLP(fx, fy)",
            "h": "dot",
            "rank": rank,
            "phi": cfg.phi,
            "hidden": cfg.hidden,
            "layers": cfg.layers,
            "n_cells": n_cells,
            "n_actions": 4,
            "pellets": [int(g) for g in pellets],
            "regress": as_dict(cfg),
        },
    )
    metrics = {
        "rank": rank,
        "phi": cfg.phi,
        "psi_loss": float(psi_curve.loss[-1]),
        "phi_loss": float(phi_curve[1][-1]),
        "matrix_mse_uvfa_vs_svd": float(np.mean((m_uvfa - m_hat) ** 2)),
        **extra,
    }
    write_json(args.metrics, metrics)
    write_csv(args.psi_loss, pd.DataFrame({"step": psi_curve.step, "loss": psi_curve.loss}))
    write_csv(args.phi_loss, pd.DataFrame({"step": phi_curve[0], "loss": phi_curve[1]}))
    curves = {"psi": psi_curve.loss}
    if cfg.phi == "conv" and len(phi_curve[0]) == len(psi_curve.step):
        curves["phi"] = phi_curve[1]
    loss_curve(args.loss_figure, psi_curve.step, curves, "MSE to target embeddings")
    print(
        f"pacman_regress: rank {rank}, {cfg.phi} phi (MSE {metrics['phi_loss']:.3g}), psi {cfg.layers}x{cfg.hidden} "
        f"(final MSE {metrics['psi_loss']:.3g}); UVFA vs rank-{rank} SVD on M: MSE {metrics['matrix_mse_uvfa_vs_svd']:.3g} "
        f"-> {args.model}"
    )


if __name__ == "__main__":
    _common.run(main)
