"""Benchmark: updates per second of the direct-bootstrapping learner (uvfa.learn.bootstrap.train_bootstrap)
and the wall time of each direct-bootstrapping experiment's default cell.

Configs come from experiments/params.yaml (the experiments' defaults), as the DVC cells read them.

Updates/s and (transition, goal) pairs/s: the fig11_bootstrap setting (2-room 10x10 LavaWorld, pixel inputs,
each model of its ``models``, its minibatch), one goal per transition, its goal_batch and all goals,
``--updates`` updates (default 2,000), training time only (LearningCurve.seconds),
torch.set_num_threads(``--threads``, default 2); side by side in one run, the straightforward learner
(parameters checked every update, psi computed twice) and today's (check_every 50, psi once).

Default cells (each run once, params as the config defaults): fig11_cell at held-out fraction 0.5,
fig12_cell at seed 0, figD_cell at its first run (four_rooms_8x8/ds_shared); ``--cells`` picks
some, ``--skip-cells`` none. fig11's default cell must take under 5 minutes: exit status 1 if not.
Rows of each cell's results are summarised (mean policy quality) so the numbers can be reported.

Run from the repository root:  python benchmarks/bootstrap.py [--cells fig11,fig12,figD]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time

import numpy as np
import torch
import yaml

from uvfa.core.config import from_mapping
from uvfa.experiments import bootstrap as bx
from uvfa.learn.bootstrap import BootstrapConfig, train_bootstrap

PARAMS = yaml.safe_load(open("experiments/params.yaml"))


def config(name: str):
    return from_mapping(bx.EXPERIMENTS[name], name, PARAMS.get(name))


def updates_per_second(updates: int, goal_batch: int, model_name: str = "literal", **learner) -> float:
    """Updates/s of train_bootstrap in the fig11 setting with ``model_name`` (bx.FIG11_MODELS); ``learner``
    overrides BootstrapConfig fields (check_every, reuse_psi)."""
    cfg = config("fig11_bootstrap")
    env = bx.lava_problem(cfg.layout, cfg.gamma)
    hist = bx.history_for(env, cfg.history_steps, cfg.episode_length, 0)
    model = bx.fig11_model(cfg, model_name, env, 0)
    boot = BootstrapConfig(steps=updates, batch_size=cfg.batch_size, lr=cfg.lr, goal_batch=goal_batch, **learner)
    curve = train_bootstrap(
        model,
        hist,
        env.x,
        env.x,
        np.arange(env.world.n_states),
        boot,
        generator=torch.Generator().manual_seed(0),
        eval_every=updates,
        next_state_table=env.world.mdp.next_state if model.form == "V" else None,
    )
    return updates / float(curve.seconds[-1])


#: the straightforward learner: parameters checked after every update, psi computed for the target and again
STRAIGHTFORWARD = {"check_every": 1, "reuse_psi": False}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--updates", type=int, default=2000)
    ap.add_argument("--cells", default="fig11,fig12,figD")
    ap.add_argument("--skip-cells", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {platform.processor() or platform.machine()}, threads {torch.get_num_threads()}")
    cfg = config("fig11_bootstrap")
    b = cfg.batch_size
    n_goals = bx.lava_problem(cfg.layout, cfg.gamma).world.n_states
    for model_name in cfg.models:
        for gb, name in (
            (0, f"one goal per transition ({b} pairs)"),
            (cfg.goal_batch, f"goal_batch {cfg.goal_batch}, the default ({b} x min({cfg.goal_batch}, G) pairs)"),
            (10_000, f"all goals per transition ({b} x G pairs)"),
        ):
            pairs = b * (min(gb, n_goals) if gb else 1)
            before = updates_per_second(args.updates, gb, model_name, **STRAIGHTFORWARD)
            after = updates_per_second(args.updates, gb, model_name)
            print(
                f"train_bootstrap, fig11 setting, model {model_name}, {name}: straightforward {before:,.0f} updates/s "
                f"({before * pairs:,.0f} pairs/s), now {after:,.0f} updates/s ({after * pairs:,.0f} pairs/s), "
                f"x{after / before:.2f}"
            )
    if args.skip_cells:
        return 0
    status = 0
    cells = {
        "fig11": lambda: bx.fig11_cell(config("fig11_bootstrap"), 0.5),
        "fig12": lambda: bx.fig12_cell(config("fig12_bootstrap"), 0),
        "figD": lambda: bx.figD_cell(config("figD_embeddings"), config("figD_embeddings").runs[0])[0],
    }
    for name in [c for c in args.cells.split(",") if c]:
        t0 = time.perf_counter()
        rows = cells[name]()
        seconds = time.perf_counter() - t0
        print(f"{name} default cell: {seconds:.1f} s, {len(rows)} rows")
        if name == "fig11":
            print(
                "  policy quality per seed:",
                [round(r["policy_quality"], 4) for r in rows],
                "held-out:",
                [round(r["policy_quality_held_out"], 4) for r in rows],
            )
            if seconds >= 300:
                print("  FAIL: fig11's default cell must run in under 5 minutes")
                status = 1
        elif name == "fig12":
            last = max(r["samples"] for r in rows)
            for m in ("transfer", "scratch"):
                print(
                    f"  {m}: policy quality (test goals) at 0 / {last} added samples:",
                    [
                        round(r["policy_quality_test"], 4)
                        for r in rows
                        if r["method"] == m and r["samples"] in (0, last)
                    ],
                )
        else:
            last = max(r["step"] for r in rows)
            print(
                "  final policy quality per seed:", [round(r["policy_quality"], 4) for r in rows if r["step"] == last]
            )
    return status


if __name__ == "__main__":
    sys.exit(main())
