"""Stage bootstrap: a UVFA learned straight from the MCAP history by direct bootstrapping (section 5.3, Equation 1).

No Horde, no factorisation: for a random transition (s_t, a_t, s_{t+1}) and a random goal g,
Q(s_t, a_t, g) moves toward r_g + gamma_g(s_{t+1}) max_a' Q(s_{t+1}, a', g) (uvfa.learn.bootstrap).
Goals are all the world's goals (every state where goals are states); a seeded fraction of (s, g) pairs is held out of every update. The scores are over the
goals the ground truth holds (every state, or the horde stage's training and scored test goals, horde.test_goals).

Outputs:
  models/bootstrap.pt                state dict of the uvfa.models.architectures two-stream Q-form UVFA
  models/bootstrap.json              its architecture, features and params
  data/bootstrap/held_out.parquet    state, goal: the (s, g) pairs held out of the updates
  reports/bootstrap/loss.csv         step, loss (DVC plot)
  reports/bootstrap.json             policy quality and MSE against Q* on held-out and trained pairs of the scored
                                     goals (DVC metrics)
On divergence (a non-finite loss or weight) it writes no model and stops with the step and params;
the loss history goes to reports/bootstrap/divergence.json.
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np
import pandas as pd
import torch

from uvfa.core.errors import ConfigError, InputError
from uvfa.core.metrics import held_out_scores
from uvfa.data.experience import read_mcap, with_goals
from uvfa.data.io import provenance, write_csv, write_json, write_parquet
from uvfa.data.tables import check_goals, check_indices, read_goal_table_q, read_world
from uvfa.learn.bootstrap import BootstrapConfig, DivergenceError, held_out_pairs, train_bootstrap
from uvfa.models.architectures import build_uvfa
from uvfa.models.networks import resolve_device
from uvfa.models.state import save_state
from uvfa.pipeline.params import as_dict, load_params, params_done


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--transitions", required=True)
    p.add_argument("--states", required=True)
    p.add_argument("--dynamics", required=True)
    p.add_argument("--q-star", required=True)
    p.add_argument("--model", required=True)
    p.add_argument("--model-config", required=True)
    p.add_argument("--held-out", required=True)
    p.add_argument("--loss", required=True)
    p.add_argument("--metrics", required=True)
    p.add_argument("--divergence", required=True)
    args = p.parse_args()
    cfg = load_params(args.params).config("bootstrap")
    params_done()
    device = resolve_device(cfg.device, "bootstrap.device")
    if cfg.compiled and (device.type != "cpu" or cfg.target_update_every != 0 or cfg.goal_batch < 1):
        raise ConfigError(
            "bootstrap.compiled: true runs on the CPU with targets from the model itself over a goal table; it needs "
            f"device cpu, target_update_every 0 and goal_batch >= 1 (got device {cfg.device}, target_update_every "
            f"{cfg.target_update_every}, goal_batch {cfg.goal_batch}); set bootstrap.compiled: false"
        )
    if device.type == "cpu":
        torch.set_num_threads(1)  # minibatches through small MLPs: threads cost more than they give
        # Subnormal floats flushed to zero, as in stages/regress.py: arithmetic on them is ~10x slower on x86, and
        # Adam's moments of weights whose gradient stays 0 sink into them. Changes only values below 1.2e-38.
        torch.set_flush_denormal(True)

    world = read_world(args.states, args.dynamics)
    n_s, n_a = world.n_states, world.n_actions
    goals = np.arange(world.n_goals)
    scored, q_star = read_goal_table_q(args.q_star, n_s, n_a)
    check_goals(scored, world.n_goals, args.q_star, args.states)
    history = with_goals(read_mcap(args.transitions), world.mdp.achieved)  # achieved(s_{t+1}) for the pseudo-reward
    check_indices(history.state, n_s, "states", args.transitions, args.states)
    check_indices(history.next_state, n_s, "states", args.transitions, args.states)
    check_indices(history.action, n_a, "actions", args.transitions, args.states)

    # The learner sees features of states, never their indices (with "observation", only the pixels).
    x_states = world.features(cfg.state_features)
    x_goals = world.goal_features(cfg.goal_features, goals)
    generator = torch.Generator().manual_seed(cfg.seed)
    model = build_uvfa(
        "two_stream",
        "Q",
        cfg.h,
        x_states.shape[1],
        x_goals.shape[1],
        n_a,
        cfg.rank,
        cfg.hidden,
        gamma=cfg.gamma_h,
        generator=generator,
    ).to(device)
    held_out = held_out_pairs(n_s, world.n_goals, cfg.held_out_fraction, generator)  # (S, G)
    boot = BootstrapConfig.from_config(cfg)  # the learner's fields of the section, by name
    try:
        curve = train_bootstrap(
            model, history, x_states, x_goals, goals, boot, generator, held_out=held_out, eval_every=cfg.log_every
        )
    except DivergenceError as exc:
        write_json(
            args.divergence,
            {"step": exc.step, "loss_history": [float(x) for x in exc.loss_history], "bootstrap": as_dict(cfg)},
        )
        raise InputError(
            f"bootstrap diverged at update {exc.step} (last loss {exc.loss_history[-1] if exc.loss_history else float('nan')}) "
            f"with bootstrap.lr={cfg.lr}, batch_size={cfg.batch_size}, target_update_every={cfg.target_update_every}, "
            f"h={cfg.h}; no model written; loss history in {args.divergence}"
        ) from None

    model = model.cpu().eval()
    with torch.no_grad():
        q_hat = model.table(torch.from_numpy(x_states), torch.from_numpy(x_goals[scored])).double().numpy()  # (G, S, A)
    held = held_out.numpy()
    result = held_out_scores(q_hat, q_star, world.mdp, scored, cfg.tau, held_out=held[:, scored])
    save_state(args.model, model)
    write_json(
        args.model_config,
        {
            "builder": "uvfa.models.architectures.build_uvfa",
            "arch": "two_stream",
            "form": "Q",
            "h": cfg.h,
            "gamma_h": cfg.gamma_h,
            "rank": cfg.rank,
            "hidden": cfg.hidden,
            "n_state_in": int(x_states.shape[1]),
            "n_goal_in": int(x_goals.shape[1]),
            "n_actions": n_a,
            "state_features": cfg.state_features,
            "goal_features": cfg.goal_features,
            "bootstrap": as_dict(cfg),
        },
    )
    s_idx, g_idx = np.nonzero(held)
    write_parquet(
        args.held_out,
        {"state": s_idx, "goal": g_idx},
        {"state": "state s of a held-out pair", "goal": "goal g of a held-out pair (never updated)"},
        provenance("bootstrap", {"bootstrap": as_dict(cfg)}, [args.transitions, args.states]),
    )
    write_csv(args.loss, pd.DataFrame({"step": curve.step, "loss": curve.loss}))
    write_json(
        args.metrics,
        {
            **result,
            "held_out_pairs": int(held.sum()),
            "pairs": int(held.size),
            "scored_goals": len(scored),
            "updates": cfg.steps,
            "tau": cfg.tau,
        },
    )
    print(
        f"bootstrap: {cfg.steps} updates; policy quality {result['policy_quality_trained']:.3f} on trained pairs, "
        f"{result['policy_quality_held_out']:.3f} on held-out pairs -> {args.model}"
    )


if __name__ == "__main__":
    _common.run(main)
