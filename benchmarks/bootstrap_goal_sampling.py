"""Probe: policy quality of direct bootstrapping (Equation 1) under different goal sampling and settings.

One run of uvfa.learn.bootstrap.train_bootstrap on a world of uvfa.envs.world (G = S, a 20,000-step random-walk
history), printing policy quality and MSE against Q* every steps/5 updates. The README's comparison
of one random goal per transition against all goals per transition comes from:

    python benchmarks/bootstrap_goal_sampling.py --goal-batch 0                      # one goal per transition
    python benchmarks/bootstrap_goal_sampling.py --goal-batch 1000                   # every goal

(both: four_rooms, h dot, 3,000 updates of 32 transitions, lr 0.001, target network every 100,
one-hot states and goals, rank 15).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from uvfa.core.metrics import held_out_scores
from uvfa.core.truth import value_iteration
from uvfa.data.experience import random_walk
from uvfa.envs.world import make_world
from uvfa.learn.bootstrap import BootstrapConfig, train_bootstrap
from uvfa.models.architectures import build_uvfa


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="four_rooms")
    p.add_argument("--h", default="dot", choices=("dot", "distance"))
    p.add_argument("--goal-batch", type=int, default=1000)
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--lr", type=float, default=0.001)
    p.add_argument("--target-update-every", type=int, default=100)
    p.add_argument("--features", default="onehot", help="state and goal features: onehot | coords | observation")
    p.add_argument("--rank", type=int, default=15)
    args = p.parse_args()
    torch.set_num_threads(1)
    world = make_world(args.env, None, 0.9)
    history = random_walk(world.mdp, world, 20000, 100, np.random.default_rng(0))
    goals = np.arange(world.n_states)
    xs = world.features(args.features, goals)
    q_star = value_iteration(world.mdp, goals)
    model = build_uvfa(
        "two_stream",
        "Q",
        args.h,
        xs.shape[1],
        xs.shape[1],
        world.n_actions,
        args.rank,
        128,
        gamma=0.9,
        generator=torch.Generator().manual_seed(0),
    )
    cfg = BootstrapConfig(
        steps=args.steps,
        batch_size=args.batch_size,
        lr=args.lr,
        target_update_every=args.target_update_every,
        goal_batch=args.goal_batch,
    )

    def evaluate(m) -> dict:
        with torch.no_grad():
            q = m.table(torch.from_numpy(xs), torch.from_numpy(xs)).double().numpy()
        r = held_out_scores(q, q_star, world.mdp, goals, 0.05)
        return {"policy_quality": r["policy_quality"], "mse": r["mse"]}

    t0 = time.perf_counter()
    curve = train_bootstrap(
        model,
        history,
        xs,
        xs,
        goals,
        cfg,
        torch.Generator().manual_seed(1),
        eval_fn=evaluate,
        eval_every=max(args.steps // 5, 1),
    )
    print(
        f"{args.env}, h {args.h}, goal_batch {args.goal_batch}, {args.steps} updates of {args.batch_size}, "
        f"lr {args.lr}, target every {args.target_update_every}: {time.perf_counter() - t0:.1f} s"
    )
    for i, step in enumerate(curve.step):
        print(
            f"  step {int(step):6d}  policy quality {curve.metrics['policy_quality'][i]:.3f}  "
            f"MSE {curve.metrics['mse'][i]:.4f}"
        )


if __name__ == "__main__":
    main()
