"""What a baselines cell costs before and around its learning: each cell's wall time in a fresh process beside the
learning seconds it reports, and the imports a fresh process pays, each in a process of its own (a benchmark).

  python benchmarks/cell_startup.py                       # three cells at 1,000 steps, the imports, 2 repeats
  python benchmarks/cell_startup.py --cells four_rooms-her_dqn-0 --steps 300 --json startup.json

1. cells: ``python stages/cell.py baselines`` as its DVC stage runs it (from experiments/, a fresh interpreter),
   with a copy of experiments/params.yaml whose ``baselines.steps`` is ``[--steps]``; its wall time, the learning
   seconds its timings file reports (uvfa.experiments.baselines: scoring left out) and the difference, the cell's
   fixed cost (interpreter, imports, world, scorer, SB3's set-up, scoring, writing).
2. imports: the wall time of ``python -c`` with nothing, with ``import torch``, with ``import torch,
   torch._dynamo`` (torch's optimiser constructor imports torch._dynamo on first use, so every learner pays it),
   and with a stage's imports (stages/_common.py, then uvfa.experiments.registry).

Each is the fastest of --repeats runs, which alternate so that all see the same machine load, with the first run
beside it (the first may read its files from disk, not the page cache). Read 1. beside 2.: the imports are what a
process that stayed warm between cells could save.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import yaml

ROOT = Path(__file__).resolve().parents[1]
CELLS = ("four_rooms-her_dqn-0", "minigrid_fourrooms-her_dqn-0", "four_rooms-uvfa_horde-0")
IMPORTS = {
    "nothing": "pass",
    "torch": "import torch",
    "torch + torch._dynamo": "import torch, torch._dynamo",
    "a stage's imports": f"import sys; sys.path.insert(0, {str(ROOT / 'stages')!r}); "
    "import _common, uvfa.experiments.registry",
}


def wall(cmd: list[str], cwd: Path) -> float:
    """Wall seconds of one run of ``cmd`` (which must succeed)."""
    start = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, check=True, capture_output=True)
    return time.perf_counter() - start


def run_cell(cell: str, params: Path, tmp: Path) -> tuple[float, float]:
    """(wall seconds, learning seconds) of one fresh ``stages/cell.py baselines`` run of ``cell``."""
    out, timings = tmp / f"{cell}.csv", tmp / f"{cell}_timings.csv"
    cmd = [sys.executable, "../stages/cell.py", "baselines", "--params", str(params), "--value", cell]
    seconds = wall([*cmd, "--out", str(out), "--timings-out", str(timings)], ROOT / "experiments")
    return seconds, float(pd.read_csv(timings)["seconds"].max())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cells", default=",".join(CELLS), help="comma-separated baselines cells, world-method-seed")
    p.add_argument("--steps", type=int, default=1000, help="the cells' one budget, environment steps")
    p.add_argument("--repeats", type=int, default=2, help="runs of each, the fastest counted")
    p.add_argument("--json", help="write the rows there")
    args = p.parse_args()
    if args.steps < 1 or args.repeats < 1:
        p.error("--steps and --repeats must be >= 1")
    cells = [c for c in args.cells.split(",") if c]
    params = yaml.safe_load((ROOT / "experiments/params.yaml").read_text())
    params["baselines"]["steps"] = [args.steps]
    cell_runs: dict[str, list[tuple[float, float]]] = {c: [] for c in cells}
    import_runs: dict[str, list[float]] = {name: [] for name in IMPORTS}
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        (tmp / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
        for _ in range(args.repeats):
            for name, code in IMPORTS.items():
                import_runs[name].append(wall([sys.executable, "-c", code], ROOT))
            for cell in cells:
                cell_runs[cell].append(run_cell(cell, tmp / "params.yaml", tmp))
    rows = []
    for cell, runs in cell_runs.items():
        seconds, learning = min(runs)  # the fastest run, and its own learning time
        first = runs[0][0] - runs[0][1]
        rows.append({"cell": cell, "wall": seconds, "learning": learning, "fixed": seconds - learning, "first": first})
    imports = {name: {"fastest": min(times), "first": times[0]} for name, times in import_runs.items()}
    print(f"| cell ({args.steps} steps) | wall s | learning s | fixed s | fixed s, first run |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for r in rows:
        print(f"| {r['cell']} | {r['wall']:.2f} | {r['learning']:.2f} | {r['fixed']:.2f} | {r['first']:.2f} |")
    print("\n| python -c | wall s | wall s, first run |\n| --- | ---: | ---: |")
    for name, t in imports.items():
        print(f"| {name} | {t['fastest']:.2f} | {t['first']:.2f} |")
    print(
        f"(the fastest of {args.repeats} runs each, and the first, which may find the files out of the page cache; "
        f"{os.cpu_count()} CPUs)"
    )
    if args.json:
        Path(args.json).write_text(json.dumps({"steps": args.steps, "cells": rows, "imports": imports}, indent=2))


if __name__ == "__main__":
    main()
