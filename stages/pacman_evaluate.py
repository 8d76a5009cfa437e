"""Stage pacman_evaluate: value maps and reach rates of test pellets no demon of the training Horde learned (section 5.2, Fig. 10, Fig. 14).

(a) Value maps V(c, g) = max_a Q(c, a, g) over every legal cell c (Pacman teleported there, as
supplement C places him by editing memory): the UVFA's beside the reference Horde's demon
trained directly on g, their MSE, and for scale the MSE of the nearest training pellet's demon
map. The same for the training pellets (UVFA vs training Horde).
(b) Reach rate: from evaluate.starts random legal starts, the fraction of runs that eat g within
evaluate.max_steps steps, for the UVFA's soft-max policy, the uniform random policy, g's own demon's
soft-max policy, the nearest training pellet's demon's, span's: g's own demon's Q table replaced by
its least-squares fit from the training demons' tables (uvfa.experiments.pacman.span_q), the best Q any psi
gives a UVFA whose state half factorises the training Horde (its ceiling), and blind's: the UVFA with a
goal-blind psi, the training pellets' mean embedding for every pellet (uvfa.experiments.pacman.goal_blind_psi),
the floor of what psi adds; temperature evaluate.tau; the same starts for all six, once with the ghosts active
(the game) and once frozen off the maze (navigation alone), with 95% Wilson intervals over the runs pooled
across test pellets. With tabular demons
(horde.demons: tabular) the demons' maps and policies are their Q tables over the legal cells.

Outputs:
  pacman/data/eval/value_maps.parquet     pellet, split, cell, x, y, horde, uvfa
  reports/pacman/per_pellet.csv           pellet, split, x, y, map_mse, ..., blind_mse, blind_corr, reach_* (DVC plot)
  reports/pacman/reach.csv                pellet, policy, ghosts, run, start_x, start_y, reached, steps, lost
  reports/pacman/reach_rates.csv          ghosts, policy, rate, low, high, runs: pooled over test pellets (DVC plot)
  reports/pacman/metrics.json             means over test (and training) pellets (DVC metric)
  reports/pacman/figures/value_maps.png   Fig. 10: training / test pellets, Horde and UVFA maps (first 5 test pellets)
  reports/pacman/figures/state_factors.png  Fig. 14: the rank-n state factors over the maze
  reports/pacman/figures/reach_rates.png  reach_rates.csv as bars: random and blind the floors, span the ceiling
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np
import pandas as pd
import torch

from uvfa.core.errors import InputError
from uvfa.data.io import provenance, write_csv, write_json, write_parquet
from uvfa.envs import ms_pacman as mp
from uvfa.experiments.pacman import (
    FIGURE_PELLETS,
    GHOSTS,
    POLICIES,
    ReachJob,
    demon_q_cells,
    goal_blind_psi,
    horde_spec,
    load_demons,
    load_uvfa,
    map_correlation,
    map_mse,
    nearest,
    network_policy,
    pellet_starts,
    reach_env,
    reach_intervals,
    reach_runs,
    reach_table,
    read_goals,
    run_reach_jobs,
    run_seed,
    span_q,
    uvfa_q,
)
from uvfa.learn.pacman import conv_phi_table
from uvfa.learn.pacman_config import SECTIONS, as_dict
from uvfa.models.networks import resolve_device
from uvfa.pipeline.params import load_params, params_done
from uvfa.plots.pacman import reach_rates, state_factors, value_maps


def ratio(a: float, b: float) -> float | None:
    return float(a / b) if b > 0 else None


def main() -> None:
    p = _common.parser(__doc__)
    p.set_defaults(params="pacman/params.yaml")
    p.add_argument("--goals", required=True)
    p.add_argument("--uvfa", required=True)
    p.add_argument("--uvfa-config", required=True)
    p.add_argument("--horde", required=True)
    p.add_argument("--horde-config", required=True)
    p.add_argument("--reference", required=True)
    p.add_argument("--reference-config", required=True)
    p.add_argument("--maps", required=True)
    p.add_argument("--per-pellet", required=True)
    p.add_argument("--reach", required=True)
    p.add_argument("--reach-rates", required=True)
    p.add_argument("--reach-figure", required=True)
    p.add_argument("--metrics", required=True)
    p.add_argument("--figure", required=True)
    p.add_argument("--factors-figure", required=True)
    args = p.parse_args()
    params = load_params(args.params, SECTIONS)
    cfg = params.config("evaluate")
    compute = params.config("compute")
    params_done()
    device = resolve_device(compute.device, "compute.device")
    torch.set_num_threads(compute.threads)

    goals = read_goals(args.goals)
    split = goals["split"].to_numpy()
    train, test = np.flatnonzero(split == "train"), np.flatnonzero(split == "test")
    train_h, mode_h, kind_h = horde_spec(args.horde_config)
    test_h, mode_r, kind_r = horde_spec(args.reference_config)
    if not np.array_equal(train_h, train) or not np.array_equal(test_h, test):
        raise InputError(f"{args.horde} / {args.reference}: pellets differ from the split in {args.goals}")
    q_horde, horde = load_demons(args.horde, mode_h, kind_h, len(train), device)
    q_ref, reference = load_demons(args.reference, mode_r, kind_r, len(test), device)
    psi, phi, kind = load_uvfa(args.uvfa, args.uvfa_config, device)

    env = reach_env(cfg.max_steps, "active")
    cells = mp.legal_cells()
    # (C, 4, 84, 84) uint8, a restart at every legal cell: only network demons and conv phi read observations
    obs = env.observe_cells() if kind != "tabular" or q_ref is None or q_horde is None else None
    table = phi if kind == "tabular" else conv_phi_table(phi, obs, device)  # (C, A, n)
    feats = mp.pellet_features()
    with torch.no_grad():
        psi_all = psi(torch.as_tensor(feats, dtype=torch.float32)).double().numpy()  # (150, n)
    q_test = uvfa_q(table, psi_all[test])  # (K, C, A)
    psi_blind = goal_blind_psi(psi_all[train])  # (n,): the floor of what psi adds, the same Q for every pellet
    q_blind = uvfa_q(table, psi_blind[None])[0]  # (C, A)
    uvfa_test, uvfa_train = q_test.max(axis=2), uvfa_q(table, psi_all[train]).max(axis=2)
    # every demon's Q over the legal cells: (K, C, A) test pellets' own demons, (G, C, A) the training Horde
    q_ref_cells = q_ref if q_ref is not None else demon_q_cells(reference, obs, device)
    q_horde_cells = q_horde if q_horde is not None else demon_q_cells(horde, obs, device)
    q_span = span_q(q_horde_cells, q_ref_cells)
    horde_test, horde_train = q_ref_cells.max(axis=2), q_horde_cells.max(axis=2)
    mse_test, mse_train = map_mse(uvfa_test, horde_test), map_mse(uvfa_train, horde_train)
    corr_test, corr_train = map_correlation(uvfa_test, horde_test), map_correlation(uvfa_train, horde_train)
    near = nearest(feats[test], feats[train])
    mse_near = map_mse(horde_train[near], horde_test)
    corr_near = map_correlation(horde_train[near], horde_test)

    def against_blind(maps):  # (G, C) demon maps against the goal-blind map, the same (C,) map for every pellet
        blind = np.broadcast_to(q_blind.max(axis=1), maps.shape)
        return map_mse(blind, maps), map_correlation(blind, maps)

    (mse_blind, corr_blind), (mse_blind_train, corr_blind_train) = against_blind(horde_test), against_blind(horde_train)

    def uvfa_network(psi_g: np.ndarray):
        psi_t = torch.as_tensor(psi_g, dtype=torch.float32, device=device)
        return network_policy(lambda x: torch.einsum("ban,n->ba", phi.all_actions(x), psi_t), cfg.tau, device)

    def network_demon(net, k):
        return network_policy(lambda x, k=k: net(x)[:, k, :], cfg.tau, device)

    # Tabular and random policies are data (ReachJob) and play on cfg.workers processes; network policies play here.
    jobs, plan = [], []  # plan: (pellet index, policy index, ghost index, starts, job index or ReachRuns)
    for j, g in enumerate(test):
        starts = pellet_starts(env, int(g), cfg, cells)
        tables = {
            "uvfa": q_test[j] if kind == "tabular" else None,
            "random": None,
            "demon": q_ref[j] if q_ref is not None else None,
            "nearest": q_horde[int(near[j])] if q_horde is not None else None,
            "span": q_span[j],
            "blind": q_blind if kind == "tabular" else None,
        }
        networks = {
            "uvfa": None if kind == "tabular" else uvfa_network(psi_all[g]),
            "random": None,
            "demon": None if q_ref is not None else network_demon(reference, j),
            "nearest": None if q_horde is not None else network_demon(horde, int(near[j])),
            "span": None,
            "blind": None if kind == "tabular" else uvfa_network(psi_blind),
        }
        for (k, name), (m, ghosts) in ((kn, gm) for kn in enumerate(POLICIES) for gm in enumerate(GHOSTS)):
            seed = run_seed(cfg, int(g), k, m)
            if networks[name] is None:
                jobs.append(ReachJob(int(g), starts, tables[name], cfg.tau, cfg.max_steps, seed, ghosts))
                plan.append((j, k, m, starts, len(jobs) - 1))
            else:
                runs = reach_runs(
                    reach_env(cfg.max_steps, ghosts),
                    networks[name],
                    int(g),
                    starts,
                    cfg.max_steps,
                    np.random.default_rng(list(seed)),
                )
                plan.append((j, k, m, starts, runs))
    played = run_reach_jobs(jobs, cfg.workers)

    rows = []
    rates = np.zeros((len(test), len(POLICIES), len(GHOSTS)))
    for j, k, m, starts, runs in plan:
        runs = played[runs] if isinstance(runs, int) else runs
        rates[j, k, m] = runs.rate
        rows.append(
            pd.DataFrame(
                {
                    "pellet": int(test[j]),
                    "policy": POLICIES[k],
                    "ghosts": GHOSTS[m],
                    "run": np.arange(len(starts)),
                    "start_x": starts[:, 0],
                    "start_y": starts[:, 1],
                    "reached": runs.reached,
                    "steps": runs.steps,
                    "lost": runs.lost,
                }
            )
        )
    reach = pd.concat(rows, ignore_index=True)
    pooled = reach_table(reach)

    meta = provenance(
        "pacman_evaluate",
        {"evaluate": as_dict(cfg), "compute": as_dict(compute)},
        [args.goals, args.uvfa, args.horde, args.reference],
    )
    shown = np.concatenate([train, test])
    maps_h, maps_u = np.concatenate([horde_train, horde_test]), np.concatenate([uvfa_train, uvfa_test])
    n_c = len(cells)
    write_parquet(
        args.maps,
        {
            "pellet": np.repeat(shown, n_c),
            "split": np.repeat(split[shown], n_c).astype(str),
            "cell": np.tile(np.arange(n_c), len(shown)),
            "x": np.tile(cells[:, 0], len(shown)),
            "y": np.tile(cells[:, 1], len(shown)),
            "horde": maps_h.reshape(-1),
            "uvfa": maps_u.reshape(-1),
        },
        {
            "pellet": "pellet g",
            "split": "train (training Horde) or test (reference Horde; unseen by the UVFA)",
            "cell": "legal cell index (uvfa.envs.ms_pacman.legal_cells)",
            "x": "Pacman x (RAM units)",
            "y": "Pacman y (RAM units)",
            "horde": "max_a Q_g(o_c, a) of g's demon at a restart in cell c",
            "uvfa": "max_a phi(c, a) . psi(g) of the UVFA",
        },
        meta,
    )
    per = pd.DataFrame(
        {
            "pellet": shown,
            "split": split[shown],
            "x": mp.PELLETS[shown, 0],
            "y": mp.PELLETS[shown, 1],
            "map_mse": np.concatenate([mse_train, mse_test]),
            "horde_map_var": maps_h.var(axis=1),
            "nearest_train": np.concatenate([train, train[near]]),
            "nearest_train_mse": np.concatenate([np.zeros(len(train)), mse_near]),
            "map_corr": np.concatenate([corr_train, corr_test]),
            "nearest_train_corr": np.concatenate([np.ones(len(train)), corr_near]),
            "blind_mse": np.concatenate([mse_blind_train, mse_blind]),
            "blind_corr": np.concatenate([corr_blind_train, corr_blind]),
            **{
                f"reach_{name}{'' if ghosts == 'active' else '_' + ghosts}": np.concatenate(
                    [np.full(len(train), np.nan), rates[:, k, m]]
                )
                for m, ghosts in enumerate(GHOSTS)
                for k, name in enumerate(POLICIES)
            },
        }
    )
    write_csv(args.per_pellet, per)
    write_csv(args.reach, reach)
    metrics = {
        "test_pellets": [int(g) for g in test],
        "train_pellets": int(len(train)),
        "legal_cells": int(n_c),
        "test_map_mse": float(mse_test.mean()),
        "train_map_mse": float(mse_train.mean()),
        "test_nearest_train_map_mse": float(mse_near.mean()),
        "test_horde_map_var": float(horde_test.var(axis=1).mean()),
        "test_map_corr": float(np.nanmean(corr_test)),
        "test_map_corr_per_pellet": [float(c) for c in corr_test],
        "train_map_corr": float(np.nanmean(corr_train)),
        "test_nearest_train_map_corr": float(np.nanmean(corr_near)),
        "test_blind_map_mse": float(mse_blind.mean()),
        "test_blind_map_corr": float(np.nanmean(corr_blind)),
        "reach_rate": {name: float(rates[:, k, 0].mean()) for k, name in enumerate(POLICIES)},
        "reach_rate_frozen": {name: float(rates[:, k, 1].mean()) for k, name in enumerate(POLICIES)},
        "reach_ci95": reach_intervals(pooled),
        "reach_ratio": {
            ghosts: {
                "uvfa_over_random": ratio(rates[:, 0, m].mean(), rates[:, 1, m].mean()),
                "uvfa_over_demon": ratio(rates[:, 0, m].mean(), rates[:, 2, m].mean()),
                "span_over_demon": ratio(rates[:, 4, m].mean(), rates[:, 2, m].mean()),
                "uvfa_over_blind": ratio(rates[:, 0, m].mean(), rates[:, 5, m].mean()),
            }
            for m, ghosts in enumerate(GHOSTS)
        },
        "demons": kind_h,
        "reach_starts": cfg.starts,
        "reach_max_steps": cfg.max_steps,
        "tau": cfg.tau,
    }
    write_json(args.metrics, metrics)
    write_csv(args.reach_rates, pooled)
    # (ghosts, policies) arrays of the pooled rate and its interval
    rate, low, high = (
        pooled.pivot(index="ghosts", columns="policy", values=c).loc[list(GHOSTS), list(POLICIES)].to_numpy()
        for c in ("rate", "low", "high")
    )
    reach_rates(
        args.reach_figure,
        list(GHOSTS),
        list(POLICIES),
        rate,
        low,
        high,
        cfg.max_steps,
        f"Ms Pacman: reach rate of the {len(test)} test pellets, {cfg.starts} starts each (tau {cfg.tau})",
    )
    shown_k = slice(0, FIGURE_PELLETS)
    value_maps(
        args.figure,
        cells,
        train,
        test[shown_k],
        horde_test[shown_k],
        uvfa_test[shown_k],
        mse_test[shown_k],
        f"Ms Pacman: UVFA from {len(train)} demons vs demons trained directly on test pellets (Fig. 10)",
    )
    state_factors(
        args.factors_figure,
        cells,
        table.mean(axis=1),
        f"Rank-{table.shape[2]} state factors phi(s) over the maze, mean over actions (Fig. 14)",
    )
    rr, rf = metrics["reach_rate"], metrics["reach_rate_frozen"]
    print(
        f"pacman_evaluate: test map MSE {metrics['test_map_mse']:.4g} (nearest training demon {metrics['test_nearest_train_map_mse']:.4g}, "
        f"train {metrics['train_map_mse']:.4g}), map correlation {metrics['test_map_corr']:.3f}; reach rate (ghosts "
        f"active / frozen) uvfa {rr['uvfa']:.3f} / {rf['uvfa']:.3f}, random {rr['random']:.3f} / {rf['random']:.3f}, "
        f"demon {rr['demon']:.3f} / {rf['demon']:.3f}, nearest {rr['nearest']:.3f} / {rf['nearest']:.3f}, span "
        f"{rr['span']:.3f} / {rf['span']:.3f}, goal-blind psi {rr['blind']:.3f} / {rf['blind']:.3f} -> {args.metrics}"
    )


if __name__ == "__main__":
    _common.run(main)
