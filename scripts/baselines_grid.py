"""The hyperparameter search behind the DQN methods of the baselines experiment: ``her_dqn`` on one world and one
seed (four_rooms, seed 0 by default), each setting one change from the base (``--params``: experiments/params.yaml's
``baselines`` section), then, in a second round, the changes that raised the score at no extra cost together;
scored by exact greedy policy quality on the training goals at every budget.

  python scripts/baselines_grid.py                      # the grid, 2 processes; a table on stdout
  python scripts/baselines_grid.py --out grid.csv       # and its rows as CSV
  python scripts/baselines_grid.py --steps 2000 --only base   # a quick check

A setting's score is the mean over the budgets of greedy training quality (the area under its learning curve
on the log-step axis); the chosen setting is the best one whose time per run stays near the base's (the
experiment's budget: 30 minutes on 2 cores for everything), frozen in params.yaml. ``seconds`` is the wall time of
the 10^5-step run, 2 settings at a time on a 2-core machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "stages"))

#: one change at a time from the base: (name, {field: value})
GRID = (
    ("base", {}),
    ("learning_starts=250", {"dqn_learning_starts": 250}),
    ("exploration_fraction=0.1", {"dqn_exploration_fraction": 0.1}),
    ("exploration_fraction=0.5", {"dqn_exploration_fraction": 0.5}),
    ("target_update_interval=250", {"dqn_target_update_interval": 250}),
    ("train_freq=1", {"dqn_train_freq": 1}),
    ("train_freq=8", {"dqn_train_freq": 8}),
    ("hidden=64", {"dqn_hidden": 64}),
    ("hidden=256", {"dqn_hidden": 256}),
    ("lr=0.0003", {"dqn_lr": 0.0003}),
    ("lr=0.003", {"dqn_lr": 0.003}),
    ("batch_size=32", {"dqn_batch_size": 32}),
    # the second round: the changes that raised the score at no extra cost, together
    ("hidden=256+target=250", {"dqn_hidden": 256, "dqn_target_update_interval": 250}),
    ("hidden=256+exploration=0.5", {"dqn_hidden": 256, "dqn_exploration_fraction": 0.5}),
    (
        "hidden=256+target=250+exploration=0.5",
        {"dqn_hidden": 256, "dqn_target_update_interval": 250, "dqn_exploration_fraction": 0.5},
    ),
)


def run_setting(args: tuple) -> list[dict]:
    """One setting: the her_dqn cell's rows on ``world`` for seed 0 only."""
    import _common  # noqa: F401  (pins the CPU kernels before numpy and torch load)

    from uvfa.experiments.baselines import baselines_cell
    from uvfa.experiments.registry import SECTIONS
    from uvfa.pipeline.params import load_params

    name, changes, world, steps, params = args
    cfg = load_params(params, SECTIONS).config("baselines")
    cfg = dataclasses.replace(cfg, steps=steps, **changes)
    result = baselines_cell(cfg, f"{world}-her_dqn-0")
    timings = result.extras["timings"]
    return [
        {
            "setting": name,
            "steps": r["steps"],
            "greedy_quality_train": r["greedy_quality_train"],
            "policy_quality_train": r["policy_quality_train"],
            "q_max": r["q_max"],
            "seconds": float(s),
        }
        for r, s in zip(result.rows, timings["seconds"])
    ]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--world", default="four_rooms")
    p.add_argument("--params", default=str(ROOT / "experiments" / "params.yaml"))
    p.add_argument("--steps", default=None, help="comma-separated budgets (default: the params' steps)")
    p.add_argument("--only", default=None, help="comma-separated setting names (default: every one)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default=None, help="CSV of every setting's rows")
    args = p.parse_args()
    import pandas as pd
    import yaml

    steps = (
        tuple(int(s) for s in args.steps.split(","))
        if args.steps
        else tuple(yaml.safe_load(Path(args.params).read_text())["baselines"]["steps"])
    )
    wanted = None if args.only is None else set(args.only.split(","))
    grid = [(n, c, args.world, steps, args.params) for n, c in GRID if wanted is None or n in wanted]
    if not grid:
        raise SystemExit(f"--only: no setting named {args.only!r}; known are {', '.join(n for n, _ in GRID)}")
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = [r for part in pool.map(run_setting, grid) for r in part]
    frame = pd.DataFrame(rows)
    if args.out:
        frame.to_csv(args.out, index=False)
    curve = frame.pivot(index="setting", columns="steps", values="greedy_quality_train")
    curve["score"] = curve.mean(axis=1)
    curve["seconds"] = frame[frame["steps"] == max(steps)].set_index("setting")["seconds"]
    order = [n for n, _ in GRID if n in curve.index]
    print(f"her_dqn on {args.world}, seed 0: greedy quality on training goals at each budget; score = their mean")
    print(curve.loc[order].to_string(float_format=lambda x: f"{x:.3f}"))


if __name__ == "__main__":
    main()
