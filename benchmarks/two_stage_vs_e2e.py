"""Benchmark: wall-clock seconds two-stage and end-to-end training need to reach the same test MSE
(section 3.1, Figure 3: "training can be sped up by an order of magnitude when using the two-stage
approach"; the paper shows it on a 2-room 7x7 LavaWorld, this runs on four-rooms).

Setup, the same for both methods in a seed:
  ground truth   V*_g(s) = max_a Q*_g(s, a) on four-rooms (gamma_ext 0.9, uvfa.core.truth.value_iteration),
                 every state a goal (G = S = 68);
  goals          a seeded random half of the states are training goals (34), the rest test goals;
  data           every (state, training goal) value: 68 x 34 entries;
  model          two_stream, V form, h = dot, rank 7, coords features (row, col in [0, 1]) for
                 states and goals, MLPs 2 -> 128 -> 128 -> 7; the same initial parameters (one
                 init seed) and the same minibatch seed for both methods;
  e2e            uvfa.learn.training.train_e2e: Adam lr 0.005 on minibatches of 20 entries;
  two-stage      stage 1: rank-7 SVD of the 68 x 34 data matrix (uvfa.learn.training.factor_targets),
                 timed; stage 2: uvfa.learn.training.train_two_stage, Adam lr 0.005, minibatches of 20
                 state rows and 20 goal rows per step;
  test MSE       over all (state, test goal) pairs, evaluated every --eval-every steps (outside
                 the clock: the seconds are training time only).

Target. e2e runs its whole budget (--steps); its best test MSE times (1 + --slack) is the target
(the slack keeps the target off e2e's single luckiest minibatch: its curve is noisy at lr 0.005).
Two-stage runs until its test MSE first reaches the target, within the same budget. If it never
does, the target becomes (1 + slack) times two-stage's own best (a level both reach) and e2e's time
is read off its curve for that level. Each method's time is the training seconds at the first
evaluation at or below the target (for two-stage plus the SVD's seconds), so the resolution is
--eval-every steps. Ratio = e2e seconds / two-stage seconds; steps to the target are shown too.

Torch runs on one CPU thread (--threads): these nets are tiny, so more threads only add overhead.
Default run: 5 seeds, about a minute on 2 cores.
Run from the repository root:  python benchmarks/two_stage_vs_e2e.py [--seeds 0,1,2,3,4]
"""

from __future__ import annotations

import argparse
import copy
import platform
import time

import numpy as np
import torch

from uvfa.core.truth import value_iteration
from uvfa.envs.world import make_world
from uvfa.learn.training import LearningCurve, data_from_table, factor_targets, train_e2e, train_two_stage
from uvfa.models.architectures import build_uvfa


def first_reach(curve: LearningCurve, target: float) -> tuple[int, float] | None:
    """(step, seconds) of the first curve point whose test MSE is <= target, or None."""
    hit = np.nonzero(curve.metrics["test_mse"] <= target)[0]
    return None if len(hit) == 0 else (int(curve.step[hit[0]]), float(curve.seconds[hit[0]]))


def run_seed(seed: int, v_star: np.ndarray, x: torch.Tensor, args) -> dict:
    n_states = v_star.shape[0]
    perm = np.random.default_rng(seed).permutation(n_states)
    train_goals, test_goals = np.sort(perm[: n_states // 2]), np.sort(perm[n_states // 2 :])
    v_test = torch.as_tensor(v_star[test_goals], dtype=torch.float32)  # (G_test, S)

    def test_mse(model) -> dict:
        return {"test_mse": float(((model.table(x, x[test_goals]) - v_test) ** 2).mean())}

    init = build_uvfa(
        "two_stream", "V", "dot", x.shape[1], x.shape[1], None, args.rank, generator=torch.Generator().manual_seed(seed)
    )

    # End-to-end: the whole budget.
    e2e_model = copy.deepcopy(init)
    data = data_from_table(v_star[train_goals], x, x[train_goals])  # entries (g, s), g a training goal
    e2e = train_e2e(
        e2e_model,
        data,
        args.steps,
        generator=torch.Generator().manual_seed(seed),
        eval_fn=test_mse,
        eval_every=args.eval_every,
    )
    best_e2e = float(e2e.metrics["test_mse"].min())
    target = (1 + args.slack) * best_e2e

    # Two-stage: SVD of the training-goal columns, then regression until it reaches the target.
    ts_model = copy.deepcopy(init)
    start = time.perf_counter()
    targets = factor_targets(v_star[train_goals].T, args.rank)  # M: (S, G_train)
    svd_seconds = time.perf_counter() - start
    ts = train_two_stage(
        ts_model,
        x,
        targets.phi,
        x[train_goals],
        targets.psi,
        args.steps,
        generator=torch.Generator().manual_seed(seed),
        eval_fn=test_mse,
        eval_every=args.eval_every,
        stop_fn=lambda point: point["test_mse"] <= target,
    )
    target_from = "e2e"
    if first_reach(ts, target) is None:
        target, target_from = (1 + args.slack) * float(ts.metrics["test_mse"].min()), "2stage"
    e2e_step, e2e_seconds = first_reach(e2e, target)
    ts_step, ts_seconds = first_reach(ts, target)
    ts_seconds += svd_seconds
    return {
        "seed": seed,
        "target": target,
        "target_from": target_from,
        "best_e2e": best_e2e,
        "e2e_step": e2e_step,
        "e2e_s": e2e_seconds,
        "ts_step": ts_step,
        "ts_s": ts_seconds,
        "svd_s": svd_seconds,
        "ratio": e2e_seconds / ts_seconds,
        "step_ratio": e2e_step / ts_step,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated seeds (goal split, init, minibatches)")
    parser.add_argument("--steps", type=int, default=8000, help="budget of updates for each method")
    parser.add_argument("--eval-every", type=int, default=25, help="steps between test-MSE evaluations")
    parser.add_argument("--slack", type=float, default=0.2, help="target = (1 + slack) * best e2e test MSE")
    parser.add_argument("--rank", type=int, default=7)
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    world = make_world("four_rooms", None, 0.9)
    q_star = value_iteration(world.mdp, np.arange(world.n_states))  # (G, S, A)
    v_star = q_star.max(axis=2)  # (G, S)
    x = torch.as_tensor(world.features("coords"))  # (row, col) / (H - 1, W - 1): one room, so no room coordinate

    print(
        f"four_rooms: {world.n_states} states, half of them training goals; two_stream V dot, rank {args.rank}, "
        f"coords features; {args.steps} steps budget, eval every {args.eval_every}, slack {args.slack}; "
        f"torch {torch.__version__}, {args.threads} thread(s), {platform.processor() or platform.machine()}"
    )
    header = (
        f"{'seed':>4} {'target MSE':>10} {'from':>6} {'e2e steps':>9} {'e2e s':>7} "
        f"{'2stage steps':>12} {'2stage s':>8} {'(svd s)':>8} {'ratio':>6} {'step ratio':>10}"
    )
    print(header)
    rows = []
    wall = time.perf_counter()
    for seed in (int(s) for s in args.seeds.split(",")):
        r = run_seed(seed, v_star, x, args)
        rows.append(r)
        print(
            f"{r['seed']:>4} {r['target']:>10.5f} {r['target_from']:>6} {r['e2e_step']:>9} {r['e2e_s']:>7.2f} "
            f"{r['ts_step']:>12} {r['ts_s']:>8.2f} {r['svd_s']:>8.4f} {r['ratio']:>6.1f} {r['step_ratio']:>10.1f}",
            flush=True,
        )
    med = {k: float(np.median([r[k] for r in rows])) for k in ("e2e_s", "ts_s", "ratio", "step_ratio")}
    print(
        f"median: e2e {med['e2e_s']:.2f} s, two-stage {med['ts_s']:.2f} s, ratio {med['ratio']:.1f} "
        f"(steps ratio {med['step_ratio']:.1f}); paper: about 10x on LavaWorld (Figure 3). "
        f"Total wall {time.perf_counter() - wall:.0f} s"
    )


if __name__ == "__main__":
    main()
