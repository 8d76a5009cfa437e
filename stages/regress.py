"""Stage regress: networks phi(s, a) and psi(g) regressed onto phi_hat and psi_hat (Algorithm 1, lines 18-24).

Outputs:
  models/uvfa.pt                  state dict of uvfa.models.networks.TwoStreamUVFA (torch.load(..., weights_only=True))
  models/uvfa.json                its architecture and feature config
  reports/regress/loss.csv        step, phi_loss, psi_loss (DVC plot)
  reports/figures/regress_loss.png
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np
import pandas as pd
import torch

from uvfa.data.io import write_csv, write_json
from uvfa.learn.regress import regress_embeddings
from uvfa.models.networks import TwoStreamUVFA, init_, resolve_device, state_action_features
from uvfa.models.state import save_state
from uvfa.plots.pipeline import loss_curve


def embedding_columns(frame: pd.DataFrame, path: str) -> list[str]:
    cols = [c for c in frame.columns if c.startswith("e") and c[1:].isdigit()]
    cols.sort(key=lambda c: int(c[1:]))
    if not cols or cols != [f"e{i}" for i in range(len(cols))]:
        raise _common.InputError(f"{path}: expected embedding columns e0..e{{n-1}}, found {list(frame.columns)}")
    return cols


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--state-embeddings", required=True)
    p.add_argument("--goal-embeddings", required=True)
    p.add_argument("--states", required=True)
    p.add_argument("--model", required=True)
    p.add_argument("--model-config", required=True)
    p.add_argument("--loss", required=True)
    p.add_argument("--loss-figure", required=True)
    args = p.parse_args()
    cfg = _common.load_params(args.params).config("regress")
    _common.params_done()
    device = resolve_device(cfg.device, "regress.device")
    if device.type == "cpu":
        torch.set_num_threads(1)  # minibatches of 20 through 128-wide MLPs: threads cost more than they give

    phi_frame = _common.read_parquet(args.state_embeddings, None)
    psi_frame = _common.read_parquet(args.goal_embeddings, None)
    e_cols = embedding_columns(phi_frame, args.state_embeddings)
    for path, frame, keys in (
        (args.state_embeddings, phi_frame, ["t", "state", "action"]),
        (args.goal_embeddings, psi_frame, ["goal"]),
    ):
        if any(k not in frame.columns for k in keys):
            raise _common.InputError(
                f"{path}: missing column(s) {', '.join(k for k in keys if k not in frame.columns)}"
            )
    if embedding_columns(psi_frame, args.goal_embeddings) != e_cols:
        raise _common.InputError(f"{args.goal_embeddings}: rank differs from {args.state_embeddings}")
    world = _common.read_world(args.states)
    n_states, n_actions = world.n_states, world.n_actions
    s_t = phi_frame["state"].to_numpy()
    _common.check_indices(s_t, n_states, "states", args.state_embeddings, args.states)
    _common.check_indices(phi_frame["action"].to_numpy(), n_actions, "actions", args.state_embeddings, args.states)
    _common.check_indices(psi_frame["goal"].to_numpy(), n_states, "goals", args.goal_embeddings, args.states)

    # The learner sees features of states, never their indices: with "observation" two states that look alike get equal inputs.
    x_phi = state_action_features(world.features(cfg.state_features, s_t), phi_frame["action"].to_numpy(), n_actions)
    x_psi = world.features(cfg.goal_features, psi_frame["goal"].to_numpy())
    rank = len(e_cols)
    generator = torch.Generator().manual_seed(cfg.seed)
    model = init_(TwoStreamUVFA(x_phi.shape[1], x_psi.shape[1], rank, cfg.hidden), generator).to(device)
    curve = regress_embeddings(
        model,
        torch.from_numpy(x_phi),
        torch.from_numpy(np.ascontiguousarray(phi_frame[e_cols].to_numpy(np.float32))),
        torch.from_numpy(x_psi),
        torch.from_numpy(np.ascontiguousarray(psi_frame[e_cols].to_numpy(np.float32))),
        steps=cfg.steps,
        lr=cfg.lr,
        batch_size=cfg.batch_size,
        generator=generator,
        log_every=cfg.log_every,
    )
    save_state(args.model, model)
    write_json(
        args.model_config,
        {
            "class": "uvfa.models.networks.TwoStreamUVFA",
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
            "regress": _common.as_dict(cfg),
        },
    )
    write_csv(args.loss, pd.DataFrame({"step": curve.step, "phi_loss": curve.phi_loss, "psi_loss": curve.psi_loss}))
    loss_curve(args.loss_figure, curve.step, {"phi": curve.phi_loss, "psi": curve.psi_loss}, "MSE to target embeddings")
    print(
        f"regress: {cfg.steps} steps, final phi loss {curve.phi_loss[-1]:.3g}, psi loss {curve.psi_loss[-1]:.3g} -> {args.model}"
    )


if __name__ == "__main__":
    _common.run(main)
