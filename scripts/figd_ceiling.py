"""What supplement D's distance forms can express on a figD world, with no network and no bootstrapping.

Fits a free embedding table (one rank-n vector per state; D_A adds a free per-goal weight vector) by full-batch Adam
to the exact arrival values W*_g(s) = gamma ** (steps from s to g) of every (goal, state) pair, minimising
mean (gamma ** D(s, g) - W*_g(s)) ** 2, and reports the policy quality of the fitted values acting through the
model (Q(s, a, g) = V(T_a(s), g), as figD scores its V models). Also the truth symmetrised without any embedding:
D(s, g) replaced by the mean or the min of the steps s -> g and g -> s. On the 2-room 10x10 LavaWorld the doors
teleport one way (room 0's door to room 1's entry, room 1's door to room 0's entry), so the steps between rooms are
not symmetric, which D_S = ||phi(s) - phi(g)|| cannot express.

Usage: python scripts/figd_ceiling.py [--env lava_2x10] [--distance ds,da] [--sharing shared] [--rank 7]
       [--iterations 6000] [--seed 0]
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import torch

from uvfa.core.metrics import held_out_scores, q_from_afterstate
from uvfa.experiments.reachability import FIGD_ENVS, FigDConfig, figd_world


def arrival_values(q_star: np.ndarray, goals: np.ndarray, gamma_ext: np.ndarray, gamma: float) -> np.ndarray:
    """W*_g(s) (G, S): 1 at s = g, gamma * max_a Q*_g(s, a) elsewhere, 0 at an externally terminal s (lava)."""
    w = gamma * q_star.max(axis=2) * (gamma_ext != 0)[None, :]
    w[np.arange(len(goals)), goals] = 1.0
    return w


def fit(
    w: np.ndarray,
    goals: np.ndarray,
    distance: str,
    rank: int,
    gamma: float,
    iterations: int,
    seed: int,
    shared: bool = True,
):
    """The fitted values (G, S) and the final loss: a free table phi (S, n) with psi_2(g) = phi(g) (shared, as figD's
    shared models), or with psi_2 a free goal table (G, n) of its own (``shared=False``, supplement D's "V without
    sharing"; it starts equal to phi(g), where the shared fit starts, and can fit steps that differ both ways); for
    D_A also a free weight table through a sigmoid."""
    gen = torch.Generator().manual_seed(seed)
    s = w.shape[1]
    phi = torch.nn.Parameter(3.0 * torch.randn(s, rank, dtype=torch.float64, generator=gen))
    weight = torch.nn.Parameter(torch.zeros(s, rank, dtype=torch.float64))
    g = torch.from_numpy(goals)
    psi_2 = None if shared else torch.nn.Parameter(phi.detach()[g].clone())
    params = [phi] + ([weight] if distance == "da" else []) + ([] if shared else [psi_2])
    opt = torch.optim.Adam(params, lr=0.05)
    target = torch.from_numpy(w)
    for _ in range(iterations):
        goal_points = phi[g] if shared else psi_2
        diff = phi[None, :, :] - goal_points[:, None, :]
        if distance == "da":
            diff = diff * torch.sigmoid(weight[g])[:, None, :]
        v = torch.exp(torch.sqrt((diff**2).sum(-1) + 1e-12) * math.log(gamma))
        loss = ((v - target) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return v.detach().numpy(), float(loss.detach())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="lava_2x10", choices=sorted(FIGD_ENVS))
    p.add_argument("--distance", default="ds,da", help="comma-separated, of ds and da")
    p.add_argument("--sharing", default="shared", help="comma-separated, of shared (psi_2 = phi) and unshared")
    p.add_argument("--rank", type=int, default=7)
    p.add_argument("--iterations", type=int, default=6000)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    torch.set_num_threads(1)
    cfg = FigDConfig()
    world = figd_world(args.env, cfg.gamma)
    mdp = world.mdp
    goals = world.goal_candidates(cfg.lava_goals)
    q = world.q_star[goals]
    w = arrival_values(q, goals, mdp.gamma_ext, cfg.gamma)
    with np.errstate(divide="ignore"):
        steps = np.log(w) / math.log(cfg.gamma)  # (G, S), inf where unreachable
    between = steps[:, goals]
    finite = np.isfinite(between) & np.isfinite(between.T)
    print(f"{args.env}: {q.shape[1]} states, {len(goals)} goals, gamma {cfg.gamma}, tau {cfg.tau}")
    print(f"mean |steps(s -> g) - steps(g -> s)| over goal pairs: {np.abs(between - between.T)[finite].mean():.2f}")
    for name, sym in (("truth", None), ("mean", lambda a, b: (a + b) / 2), ("min", np.minimum)):
        d = steps.copy()
        if sym is not None:
            d[:, goals] = sym(between, between.T)
        v = np.where(np.isfinite(d), cfg.gamma**d, 0.0)
        s = held_out_scores(q_from_afterstate(v, mdp), q, mdp, goals, cfg.tau)
        print(f"{name:>5s} (no embedding): policy quality {s['policy_quality']:.4f}, mse {s['mse']:.6f}")
    distances, sharings = args.distance.split(","), args.sharing.split(",")
    for name, given, allowed in (
        ("--distance", distances, ("ds", "da")),
        ("--sharing", sharings, ("shared", "unshared")),
    ):
        for value in given:
            if value not in allowed:
                raise SystemExit(f"{name}: each of {', '.join(allowed)}, got {value!r}")
    for sharing in sharings:
        for distance in distances:
            v, loss = fit(w, goals, distance, args.rank, cfg.gamma, args.iterations, args.seed, sharing == "shared")
            s = held_out_scores(q_from_afterstate(v, mdp), q, mdp, goals, cfg.tau)
            print(
                f"{distance} table, {sharing}, rank {args.rank}, {args.iterations} iterations: fit loss {loss:.6f}, "
                f"policy quality {s['policy_quality']:.4f}, mse {s['mse']:.6f}"
            )


if __name__ == "__main__":
    main()
