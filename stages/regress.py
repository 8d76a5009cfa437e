"""Stage regress: networks phi(s, a) and psi(g) regressed onto phi_hat and psi_hat (Algorithm 1, lines 18-24).

Outputs:
  models/uvfa.pt                  state dict of uvfa.models.architectures.TwoStreamUVFA (torch.load(..., weights_only=True))
  models/uvfa.json                its architecture and feature config
  reports/regress/loss.csv        step, phi_loss, psi_loss (DVC plot)
  reports/figures/regress_loss.png
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np
import pandas as pd
import torch

from uvfa.core.errors import ConfigError, InputError
from uvfa.data.io import read_parquet, write_csv, write_json
from uvfa.data.tables import check_indices, read_world
from uvfa.learn.training import train_two_stage
from uvfa.models.architectures import build_uvfa
from uvfa.models.networks import resolve_device, state_action_features
from uvfa.models.state import save_state
from uvfa.pipeline.params import as_dict, load_params, params_done
from uvfa.plots.pipeline import loss_curve


def embedding_columns(frame: pd.DataFrame, path: str) -> list[str]:
    cols = [c for c in frame.columns if c.startswith("e") and c[1:].isdigit()]
    cols.sort(key=lambda c: int(c[1:]))
    if not cols or cols != [f"e{i}" for i in range(len(cols))]:
        raise InputError(f"{path}: expected embedding columns e0..e{{n-1}}, found {list(frame.columns)}")
    return cols


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--state-embeddings", required=True)
    p.add_argument("--goal-embeddings", required=True)
    p.add_argument("--states", required=True)
    p.add_argument("--dynamics", required=True)
    p.add_argument("--model", required=True)
    p.add_argument("--model-config", required=True)
    p.add_argument("--loss", required=True)
    p.add_argument("--loss-figure", required=True)
    args = p.parse_args()
    cfg = load_params(args.params).config("regress")
    params_done()
    device = resolve_device(cfg.device, "regress.device")
    if cfg.compiled and device.type != "cpu":
        raise ConfigError(
            f"regress.compiled: true runs on the CPU; set regress.device: cpu or regress.compiled: false (got device "
            f"{cfg.device})"
        )
    if device.type == "cpu":
        torch.set_num_threads(1)  # minibatches of 20 through 128-wide MLPs: threads cost more than they give
        # Subnormal floats flushed to zero: Adam's first moment of a weight whose gradient stays 0 (a dead ReLU unit's)
        # decays to the smallest subnormal and stays there (0.9 x 1 ulp rounds back to 1 ulp), and arithmetic on
        # subnormals is ~10x slower on x86, which doubled the regression's step time. Changes only values
        # below 1.2e-38 (a process-wide CPU flag, the same on every x86-64 machine).
        torch.set_flush_denormal(True)

    phi_frame = read_parquet(args.state_embeddings, None)
    psi_frame = read_parquet(args.goal_embeddings, None)
    e_cols = embedding_columns(phi_frame, args.state_embeddings)
    for path, frame, keys in (
        (args.state_embeddings, phi_frame, ["t", "state", "action"]),
        (args.goal_embeddings, psi_frame, ["goal"]),
    ):
        if any(k not in frame.columns for k in keys):
            raise InputError(f"{path}: missing column(s) {', '.join(k for k in keys if k not in frame.columns)}")
    if embedding_columns(psi_frame, args.goal_embeddings) != e_cols:
        raise InputError(f"{args.goal_embeddings}: rank differs from {args.state_embeddings}")
    world = read_world(args.states, args.dynamics)
    n_states, n_actions = world.n_states, world.n_actions
    s_t = phi_frame["state"].to_numpy()
    check_indices(s_t, n_states, "states", args.state_embeddings, args.states)
    check_indices(phi_frame["action"].to_numpy(), n_actions, "actions", args.state_embeddings, args.states)
    check_indices(psi_frame["goal"].to_numpy(), world.n_goals, "goals", args.goal_embeddings, args.states)

    # The learner sees features of states, never their indices: with "observation" two states that look alike get equal inputs.
    x_phi = state_action_features(world.features(cfg.state_features, s_t), phi_frame["action"].to_numpy(), n_actions)
    x_psi = world.goal_features(cfg.goal_features, psi_frame["goal"].to_numpy())
    rank = len(e_cols)
    generator = torch.Generator().manual_seed(cfg.seed)
    # Algorithm 1's phi(s_t, a_t) takes the action as an input: to the architecture a row is an (s, a)
    # pair with features [x_s, one-hot a], so it is the two-stream model over such rows (as fig9_horde builds it).
    model = build_uvfa(
        "two_stream", "V", "dot", x_phi.shape[1], x_psi.shape[1], None, rank, cfg.hidden, generator=generator
    ).to(device)
    curve = train_two_stage(
        model,
        x_phi,
        np.ascontiguousarray(phi_frame[e_cols].to_numpy(np.float32)),
        x_psi,
        np.ascontiguousarray(psi_frame[e_cols].to_numpy(np.float32)),
        cfg.steps,
        generator=generator,
        lr=cfg.lr,
        batch_size=cfg.batch_size,
        eval_every=cfg.log_every,
        fused_adam=cfg.fused_adam,
        compiled=cfg.compiled,
    )
    phi_loss, psi_loss = curve.metrics["phi_loss"], curve.metrics["psi_loss"]
    save_state(args.model, model)
    write_json(
        args.model_config,
        {
            "class": "uvfa.models.architectures.TwoStreamUVFA",
            "arch": "two_stream",
            "form": "V",
            "rows": "state_action",
            "h": "dot",
            "rank": rank,
            "hidden": cfg.hidden,
            "n_phi_in": int(x_phi.shape[1]),
            "n_psi_in": int(x_psi.shape[1]),
            "n_actions": n_actions,
            "state_features": cfg.state_features,
            "goal_features": cfg.goal_features,
            "grid_height": world.height,
            "grid_width": world.width,
            "n_rooms": world.n_rooms,
            "kind": world.kind,
            "regress": as_dict(cfg),
        },
    )
    write_csv(args.loss, pd.DataFrame({"step": curve.step, "phi_loss": phi_loss, "psi_loss": psi_loss}))
    loss_curve(args.loss_figure, curve.step, {"phi": phi_loss, "psi": psi_loss}, "MSE to target embeddings")
    print(f"regress: {cfg.steps} steps, final phi loss {phi_loss[-1]:.3g}, psi loss {psi_loss[-1]:.3g} -> {args.model}")


if __name__ == "__main__":
    _common.run(main)
