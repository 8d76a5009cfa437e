"""Benchmark: exact policy evaluation (uvfa.core.policy.evaluate_policy) at S = 68, ~1,000 and ~10,000 states.

Side by side in one run, on the same soft-max policies of random Q tables (``--goals`` goals, default 16, drawn
from the states with a seeded generator; tau 0.5):

    one-hot      the earlier dense solve: P = einsum over an (S, A, S) one-hot, then np.linalg.solve per goal
    dense        P written by scatter (A entries a row), then np.linalg.solve per goal      (method="dense")
    sparse       block-diagonal sparse P of many goals, factorised by SuperLU (spsolve)     (method="sparse")
    auto         what policy_quality uses: dense up to DENSE_MAX_STATES states, sparse above

Worlds: four-rooms (68 states), layouts/rooms_32x32.txt (1,048) and layouts/rooms_100x100.txt (10,040).
Dense solves are skipped where their (G, S, S) matrix would pass ``--dense-limit-gb`` (default 1 GB), the
one-hot where its (S, A, S) one-hot would. Seconds are the best of ``--repeats`` (default 3) for all the goals;
"max |dv|" is the largest difference from the first method run. Last, per world, the seconds of one whole
uvfa.core.policy.policy_quality call on the same goals (three evaluations: the model's policy, Q*'s and the
uniform one) for Q* plus noise.

Run from the repository root:  python benchmarks/policy.py [--goals 16]
Exit status 1 when two methods differ by more than 1e-9.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time

import numpy as np

from uvfa.core import policy
from uvfa.core.mdp import TabularMDP
from uvfa.core.truth import goal_tables, value_iteration
from uvfa.envs.gridworld import grid_mdp, load_layout

WORLDS = (("four_rooms", None), ("file", "layouts/rooms_32x32.txt"), ("file", "layouts/rooms_100x100.txt"))


def one_hot_solve(mdp: TabularMDP, goals: np.ndarray, pi: np.ndarray) -> np.ndarray:
    """The earlier evaluate_policy: P from an (S, A, S) one-hot."""
    reward, discount = goal_tables(mdp, goals)
    n_states = mdp.n_states
    onehot = np.eye(n_states)[mdp.next_state]  # (S, A, S)
    p = np.einsum("gsa,sat->gst", pi * discount, onehot)
    r = (pi * reward).sum(axis=2)
    lhs = np.eye(n_states)[None] - p
    return np.linalg.solve(lhs, r[..., None])[..., 0]


def best_of(repeats: int, fn) -> tuple[float, np.ndarray]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--goals", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--dense-limit-gb", type=float, default=1.0)
    args = ap.parse_args()
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}; "
        f"DENSE_MAX_STATES = {policy.DENSE_MAX_STATES}, best of {args.repeats}"
    )
    print(f"{'world':<26} {'S':>6} {'G':>3} {'method':<8} {'seconds':>9} {'ms/goal':>9} {'max |dv|':>9}")
    status = 0
    for name, layout_file in WORLDS:
        mdp = grid_mdp(load_layout(name, layout_file), 0.9)
        n, a = mdp.n_states, mdp.n_actions
        rng = np.random.default_rng(0)
        goals = np.sort(rng.choice(n, size=min(args.goals, n), replace=False))
        pi = policy.softmax_policy(rng.standard_normal((len(goals), n, a)), 0.5)
        dense_gb = len(goals) * n * n * 8 / 1e9
        methods = []
        if n * a * n * 8 / 1e9 <= args.dense_limit_gb and dense_gb <= args.dense_limit_gb:
            methods.append(("one-hot", lambda: one_hot_solve(mdp, goals, pi)))
        if dense_gb <= args.dense_limit_gb:
            methods.append(("dense", lambda: policy.evaluate_policy(mdp, goals, pi, "dense")))
        methods += [
            ("sparse", lambda: policy.evaluate_policy(mdp, goals, pi, "sparse")),
            ("auto", lambda: policy.evaluate_policy(mdp, goals, pi)),
        ]
        ref = None
        for method, fn in methods:
            seconds, v = best_of(args.repeats, fn)
            ref = v if ref is None else ref
            diff = float(np.abs(v - ref).max())
            status |= int(diff > 1e-9)
            label = layout_file or name
            print(
                f"{label:<26} {n:>6} {len(goals):>3} {method:<8} {seconds:>9.4f} {1e3 * seconds / len(goals):>9.2f} "
                f"{diff:>9.1e}"
            )
        # the whole measure: policy quality of a noisy Q* (three evaluations; Q* itself from value iteration, untimed)
        q_star = value_iteration(mdp, goals)
        q_hat = q_star + 0.05 * rng.standard_normal(q_star.shape)
        seconds, quality = best_of(args.repeats, lambda: policy.policy_quality(q_hat, q_star, mdp, goals, 0.05))
        print(
            f"{label:<26} {n:>6} {len(goals):>3} policy_quality of a noisy Q*: {seconds:.4f} s in all, "
            f"mean {np.nanmean(quality):.4f}"
        )
    return status


if __name__ == "__main__":
    sys.exit(main())
