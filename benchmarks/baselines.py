"""Where a DQN baselines cell's time goes, today's code beside the straightforward version in one run (a benchmark).

  python benchmarks/baselines.py                                      # minigrid_fourrooms and four_rooms, 20,000 steps
  python benchmarks/baselines.py --worlds four_rooms --steps 5000 --json baselines.json

Per world, the settings of experiments/params.yaml's ``baselines`` section (uvfa.experiments.baselines), seed 0:

1. training: ``her_dqn`` (SB3 DQN with uvfa.learn.her.PseudoDiscountHerReplayBuffer) for --steps environment
   steps, each from the same seed, after one short untimed run that pays the one-off imports. The variants
   (:data:`VARIANTS`) run in turn for --rounds rounds, and each one's fastest ``learn`` counts: SB3 as shipped (its
   default Adam, a loop of tensor operations per parameter, and a first layer that multiplies the whole
   observation), then with the fused Adam kernel, then as the cells run it (fused Adam and the first layer's
   one-hot keys read by lookup, uvfa.learn.her.LookupFirstLayer). They round differently, so their Q tables
   differ; the table prints how far apart (max |dQ|) each ends from the cells'.
2. scoring: the Q table of the trained model on every (goal, state) pair, as the cells read it
   (uvfa.learn.her.dqn_q_table: the first layer on states and goals apart, summed per pair) against the
   straightforward read (``q_net`` on every pair's observation, GoalEnvView.pair_observations, a block of goals at a
   time), seconds of each (best of --repeats) and their max |dQ| (float32 rounding); exit status 1 if that exceeds
   --tolerance.

Also the one-off costs of a cell before it learns: building the world (a Minigrid world is enumerated by
breadth-first search) and the scorer's solves of Q*'s policies (uvfa.experiments.baselines.Scorer).

3. the matrix products under the kernel pins: microseconds of one DQN update's first-layer product (a batch of 64
   rows of 1,044 features times 256 units, Minigrid's one-hot states and two goals) and of one action choice (a
   batch of 1), in a fresh process under each MKL_CBWR: COMPATIBLE, the pin of every stage (stages/_common.py: the
   same bits on Intel and AMD CPUs), against AUTO (MKL's fastest branch for the CPU, whose bits differ between
   CPUs). The pins cost the DQN cells what this ratio says on their matrix products.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "stages"))
import _common  # noqa: E402,F401  (the CPU kernel pins, as in a stage)


def direct_q_table(model, view, goals: np.ndarray, chunk: int = 65536) -> np.ndarray:
    """The straightforward read: ``q_net`` on each pair's whole observation, about ``chunk`` pairs a block."""
    import torch

    per_block = max(1, chunk // view.n_states)
    out = []
    with torch.no_grad():
        for lo in range(0, len(goals), per_block):
            table = view.pair_observations(goals[lo : lo + per_block])
            batch = {k: torch.as_tensor(v) for k, v in table.items()}
            out.append(model.policy.q_net(batch).double().numpy())
    return np.concatenate(out).reshape(len(goals), view.n_states, -1)


def best_of(fn, repeats: int) -> tuple[float, object]:
    best, value = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        value = fn()
        best = min(best, time.perf_counter() - start)
    return best, value


#: the training runs side by side: SB3 as shipped (its per-parameter Adam loop, the first layer a product with the
#: whole observation), fused Adam alone, and what the cells run (fused Adam and the first layer's one-hot keys read
#: by lookup, uvfa.learn.her.LookupFirstLayer)
VARIANTS = {
    "stock": {"fused_adam": False, "lookup_first_layer": False},
    "fused": {"fused_adam": True, "lookup_first_layer": False},
    "cells": {"fused_adam": True, "lookup_first_layer": True},
}


def measure(world_name: str, steps: int, repeats: int, rounds: int) -> dict:
    import dataclasses

    import torch

    from uvfa.core.goals import split_candidates
    from uvfa.envs.goal_env import GoalEnvView
    from uvfa.envs.world import make_world
    from uvfa.experiments.baselines import Scorer
    from uvfa.experiments.registry import SECTIONS
    from uvfa.learn.her import dqn_q_table, train_goal_dqn
    from uvfa.pipeline.params import load_params

    torch.set_num_threads(1)  # as a cell does
    torch.set_flush_denormal(True)
    cfg = load_params(ROOT / "experiments/params.yaml", SECTIONS).config("baselines", exclude=("runs", "seeds"))
    start = time.perf_counter()
    world = make_world(world_name, None, cfg.gamma)
    build = time.perf_counter() - start
    # seed 0's goal split, as a cell draws it (default_rng([seed, 0]) over the world's goal candidates)
    train, held = split_candidates(world.goal_candidates(False), cfg.train_goal_fraction, [0, 0], "train_goal_fraction")
    goals = np.concatenate([train, held])
    start = time.perf_counter()
    Scorer(world, train, held, cfg.tau)
    scorer = time.perf_counter() - start
    view = GoalEnvView(world, cfg.state_features, cfg.goal_features, max_episode_steps=cfg.episode_length, goals=train)
    row: dict = {"world": world_name, "states": world.n_states, "goals": len(goals), "steps": steps}
    row.update(world_seconds=build, scorer_seconds=scorer)
    # a short run first, so that no timed run pays for the one-off imports (torch's optimiser loads torch._dynamo)
    train_goal_dqn(view, cfg.dqn_config(), "pseudo_discount", cfg.gamma, 0, [min(steps, 200)], lambda *_: None)
    models, seconds = {}, {name: [] for name in VARIANTS}
    for _ in range(rounds):  # the variants in turn, round after round, so that all of them see the same machine
        for name, changes in VARIANTS.items():
            dqn = dataclasses.replace(cfg.dqn_config(), **changes)
            start = time.perf_counter()
            models[name] = train_goal_dqn(view, dqn, "pseudo_discount", cfg.gamma, 0, [steps], lambda *_: None)
            seconds[name].append(time.perf_counter() - start)
    for name, times in seconds.items():
        row[f"train_seconds_{name}"] = min(times)
    model = models["cells"]
    row["read_seconds_direct"], direct = best_of(lambda: direct_q_table(model, view, goals), repeats)
    row["read_seconds_split"], split = best_of(lambda: dqn_q_table(model, view, goals), repeats)
    row["read_max_abs_diff"] = float(np.abs(direct - split).max())
    row["q_max"] = float(np.abs(direct).max())
    for name in ("stock", "fused"):
        row[f"{name}_max_abs_diff"] = float(np.abs(dqn_q_table(models[name], view, goals) - split).max())
    return row


#: the first-layer products under the stages' pins (argv: the stages folder, MKL_CBWR, reps), in a process of its own
#: because MKL reads MKL_CBWR once, when torch loads it
MATMUL = """
import os, sys, time
sys.path.insert(0, sys.argv[1])
import _common  # the stages' kernel pins
os.environ["MKL_CBWR"] = sys.argv[2]  # before torch, and so MKL, loads
import torch
torch.set_num_threads(1)
g = torch.Generator().manual_seed(0)
w, b = torch.randn(256, 1044, generator=g), torch.randn(256, generator=g)
out = {}
reps64 = int(sys.argv[3])
for rows, reps in ((64, reps64), (1, 4 * reps64)):
    x = torch.randn(rows, 1044, generator=g)
    for _ in range(50):
        torch.nn.functional.linear(x, w, b)
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(reps):
            torch.nn.functional.linear(x, w, b)
        best = min(best, (time.perf_counter() - start) / reps * 1e6)
    out[rows] = best
print(out[64], out[1])
"""


def matmul_micros(cbwr: str, reps: int = 1000) -> tuple[float, float]:
    """(batch-64, batch-1) microseconds of the first-layer product in a fresh process: the stages' pins with
    ``MKL_CBWR`` = ``cbwr`` (``AUTO``: MKL's own choice); the best of 3 runs of ``reps`` products (4 x ``reps``
    for batch 1)."""
    import subprocess

    cmd = [sys.executable, "-c", MATMUL, str(ROOT / "stages"), cbwr, str(reps)]
    b64, b1 = (float(v) for v in subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.split())
    return b64, b1


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--worlds", default="minigrid_fourrooms,four_rooms", help="comma-separated registered worlds")
    p.add_argument("--steps", type=int, default=20000, help="environment steps of each training run")
    p.add_argument("--repeats", type=int, default=3, help="reads of the Q table, the best one counted")
    p.add_argument("--rounds", type=int, default=2, help="training runs of each variant, in turn; the fastest counted")
    p.add_argument("--tolerance", type=float, default=1e-4, help="largest |dQ| allowed between the two reads")
    p.add_argument("--matmul-reps", type=int, default=1000, help="products per timed run of the MKL comparison")
    p.add_argument("--json", help="write the rows there")
    args = p.parse_args()
    if min(args.steps, args.repeats, args.rounds, args.matmul_reps) < 1:
        p.error("--steps, --repeats, --rounds and --matmul-reps must be >= 1")
    rows = [measure(w, args.steps, args.repeats, args.rounds) for w in args.worlds.split(",")]
    print(
        "| world | states | goals | world s | scorer s | train s, stock | train s, fused Adam | train s, cells "
        "| stock / cells | Q read s, direct | Q read s, split | ratio | max abs dQ of the reads "
        "| max abs dQ, stock vs cells | max abs dQ, fused vs cells |"
    )
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        print(
            f"| {r['world']} | {r['states']} | {r['goals']} | {r['world_seconds']:.2f} | {r['scorer_seconds']:.2f} "
            f"| {r['train_seconds_stock']:.2f} | {r['train_seconds_fused']:.2f} | {r['train_seconds_cells']:.2f} "
            f"| {r['train_seconds_stock'] / r['train_seconds_cells']:.2f} "
            f"| {r['read_seconds_direct']:.3f} | {r['read_seconds_split']:.3f} "
            f"| {r['read_seconds_direct'] / r['read_seconds_split']:.1f} "
            f"| {r['read_max_abs_diff']:.2e} | {r['stock_max_abs_diff']:.2e} | {r['fused_max_abs_diff']:.2e} |"
        )
    print(
        f"({args.steps} environment steps of her_dqn, seed 0, per run, the fastest of {args.rounds} rounds; "
        f"Q reads best of {args.repeats})"
    )
    mkl = {cbwr: matmul_micros(cbwr, args.matmul_reps) for cbwr in ("COMPATIBLE", "AUTO")}
    print("\n| MKL_CBWR | us, 64 x 1044 @ 1044 x 256 | us, 1 x 1044 @ 1044 x 256 |\n| --- | ---: | ---: |")
    for cbwr, (b64, b1) in mkl.items():
        print(f"| {cbwr} | {b64:.1f} | {b1:.1f} |")
    print(
        f"COMPATIBLE / AUTO: {mkl['COMPATIBLE'][0] / mkl['AUTO'][0]:.2f} (batch 64), "
        f"{mkl['COMPATIBLE'][1] / mkl['AUTO'][1]:.2f} (batch 1)"
    )
    if args.json:
        Path(args.json).write_text(json.dumps({"steps": args.steps, "rows": rows, "matmul_us": mkl}, indent=2))
    bad = [r["world"] for r in rows if r["read_max_abs_diff"] > args.tolerance]
    if bad:
        print(f"the two Q reads differ by more than {args.tolerance} on {', '.join(bad)}")
        sys.exit(1)


if __name__ == "__main__":
    main()
