"""Stage evaluate: Q_hat(s, a, g) = phi(s, a) . psi(g) for all states, actions and goals; MSE and policy quality.

Outputs:
  data/eval/predictions.parquet   goal, state, action, value, split
  reports/metrics.json            train/test MSE and policy quality (DVC metrics)
  reports/floors.json             train/test policy quality of the floors: random, a goal-blind psi (DVC metrics)
  reports/per_goal.csv            goal, room, row, col, split, mse, policy_quality (DVC plot)
  reports/figures/value_maps.png  UVFA vs Q* for a few test goals, with greedy arrows (as in Fig. 8)
  reports/figures/embeddings.png  phi(s) and psi(g) on the map
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np
import pandas as pd
import torch

from uvfa.core.config import FEATURES
from uvfa.core.errors import InputError
from uvfa.core.metrics import floors, per_goal_metrics, summarise
from uvfa.data.io import provenance, read_json, read_parquet, write_csv, write_json, write_parquet
from uvfa.data.tables import check_goals, read_table_q, read_world
from uvfa.models.architectures import UVFA, build_uvfa
from uvfa.models.networks import resolve_device, state_action_features
from uvfa.models.state import load_state
from uvfa.pipeline.params import as_dict, load_params, params_done
from uvfa.plots.pipeline import embedding_maps, value_maps


def load_model(path: str, config_path: str, device: torch.device) -> tuple[UVFA, dict]:
    config = read_json(config_path)
    if not isinstance(config, dict):
        raise InputError(f"{config_path}: not a uvfa model config (expected a JSON object)")
    for key in ("n_phi_in", "n_psi_in", "rank", "hidden"):
        value = config.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InputError(f"{config_path}: '{key}' must be a positive integer, got {value!r}")
    for key in ("state_features", "goal_features"):
        if config.get(key) not in FEATURES:
            raise InputError(f"{config_path}: '{key}' must be one of {', '.join(FEATURES)}, got {config.get(key)!r}")
    # phi over (s, a) rows, psi over goals: the model stages/regress.py builds (its weights replace the init)
    model = build_uvfa(
        "two_stream", "V", "dot", config["n_phi_in"], config["n_psi_in"], None, config["rank"], config["hidden"]
    )
    state = load_state(path)
    try:
        model.load_state_dict(state)
    except RuntimeError as exc:  # the weights do not fit the config's shapes
        raise InputError(f"{path}: does not fit {config_path} ({exc})".splitlines()[0]) from None
    return model.to(device).eval(), config


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--model", required=True)
    p.add_argument("--model-config", required=True)
    p.add_argument("--states", required=True)
    p.add_argument("--dynamics", required=True)
    p.add_argument("--q-star", required=True)
    p.add_argument("--goals", required=True)
    p.add_argument("--predictions", required=True)
    p.add_argument("--metrics", required=True)
    p.add_argument("--floors", required=True)
    p.add_argument("--per-goal", required=True)
    p.add_argument("--figures", required=True)
    args = p.parse_args()
    cfg = load_params(args.params).config("evaluate")
    params_done()
    device = resolve_device(cfg.device, "evaluate.device")

    world = read_world(args.states, args.dynamics)
    mdp = world.mdp
    goal_table = read_parquet(args.goals, ["goal", "split"]).sort_values("goal")
    goals = goal_table["goal"].to_numpy()
    split = goal_table["split"].to_numpy().astype(str)
    check_goals(goals, world.n_goals, args.goals, args.states)  # the goals scored (horde.test_goals)
    q_star = read_table_q(args.q_star, goals, mdp.n_states, mdp.n_actions)
    model, config = load_model(args.model, args.model_config, device)

    s_idx, a_idx = np.meshgrid(np.arange(mdp.n_states), np.arange(mdp.n_actions), indexing="ij")
    x_phi = state_action_features(world.features(config["state_features"], s_idx.ravel()), a_idx.ravel(), mdp.n_actions)
    x_psi = world.goal_features(config["goal_features"], goals)
    if (x_phi.shape[1], x_psi.shape[1]) != (config["n_phi_in"], config["n_psi_in"]):
        raise InputError(
            f"{args.model_config}: the model takes inputs of {config['n_phi_in']} and {config['n_psi_in']} features, "
            f"but this layout gives {x_phi.shape[1]} and {x_psi.shape[1]}"
        )
    with torch.no_grad():
        xp, xg = torch.from_numpy(x_phi).to(device), torch.from_numpy(x_psi).to(device)
        q_hat = model.table(xp, xg).cpu().double().numpy().reshape(len(goals), mdp.n_states, mdp.n_actions)
        phi_sa = model.embed_state(xp).cpu().double().numpy()  # (S * A, n), row s * A + a
        phi_states = phi_sa.reshape(mdp.n_states, mdp.n_actions, -1).mean(axis=1)
        psi_goals = model.embed_goal(xg).cpu().double().numpy()

    per_goal = per_goal_metrics(q_hat, q_star, mdp, goals, cfg.tau)
    summary = summarise(per_goal["mse"], per_goal["policy_quality"], split)
    # the floors beside the UVFA's quality: the uniform policy, and a psi that ignores the goal (every goal gets the
    # mean of the training goals' Q*): what the goal embedding adds is the distance above the second
    floor = floors(q_star, mdp, goals, split == "train", "Q", cfg.tau)

    meta = provenance(
        "evaluate",
        {"evaluate": as_dict(cfg)},
        [args.model, args.model_config, args.states, args.dynamics, args.q_star, args.goals],
    )
    g, s, a = np.meshgrid(goals, np.arange(mdp.n_states), np.arange(mdp.n_actions), indexing="ij")
    write_parquet(
        args.predictions,
        {
            "goal": g.ravel(),
            "state": s.ravel(),
            "action": a.ravel(),
            "value": q_hat.ravel(),
            "split": np.repeat(split, mdp.n_states * mdp.n_actions),
        },
        {
            "goal": "goal state g",
            "state": "state s",
            "action": "action a",
            "value": "Q_hat(s, a, g) = phi(s, a) . psi(g)",
            "split": "train (a demon's goal) or test (unseen goal)",
        },
        meta,
    )
    write_json(args.metrics, {**summary, "tau": cfg.tau})
    write_json(
        args.floors,
        {
            **{
                name: {f: float(np.nanmean(floor[f][split == name])) for f in ("random", "goal_blind")}
                for name in sorted(set(split.tolist()))
            },
            "tau": cfg.tau,
        },
    )
    goal_cells = world.goal_cell(goals)  # (G, 3) room, row, col
    write_csv(
        args.per_goal,
        pd.DataFrame(
            {
                "goal": goals,
                "room": goal_cells[:, 0],
                "row": goal_cells[:, 1],
                "col": goal_cells[:, 2],
                "split": split,
                "mse": per_goal["mse"],
                "policy_quality": per_goal["policy_quality"],
            }
        ),
    )

    test = goals[split == "test"]
    pick = test[np.unique(np.linspace(0, len(test) - 1, min(cfg.figure_goals, len(test))).round().astype(int))]
    rows = np.searchsorted(goals, pick)  # q_hat's rows are the goals in sorted order, not indexed by goal
    view = world.map_view()  # rooms side by side
    title = "Test goals (never given a demon): UVFA (top) vs ground truth Q* (bottom)"
    if view.moves:
        value_maps(f"{args.figures}/value_maps.png", view, pick, q_hat[rows], q_star[rows], title)
        embedding_maps(f"{args.figures}/embeddings.png", view, phi_states, psi_goals, goals)
    else:  # several states a cell (headings, a key): each cell's mean over its states of max_a Q, no arrows
        value_maps(
            f"{args.figures}/value_maps.png",
            view,
            view.point_of_goal[pick],
            view.project(q_hat[rows].max(axis=2))[..., None],
            view.project(q_star[rows].max(axis=2))[..., None],
            title,
            arrows=False,
            label="max_a Q(s, a, g), mean over the states of a cell",
        )
        embedding_maps(
            f"{args.figures}/embeddings.png", view, view.project(phi_states.T).T, psi_goals, view.point_of_goal[goals]
        )
    tr, te = summary.get("train", {}), summary.get("test", {})
    print(
        f"evaluate: train mse {tr.get('mse', float('nan')):.4g} quality {tr.get('policy_quality', float('nan')):.3f}; "
        f"test mse {te.get('mse', float('nan')):.4g} quality {te.get('policy_quality', float('nan')):.3f}"
    )


if __name__ == "__main__":
    _common.run(main)
