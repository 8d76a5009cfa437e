"""Wall-clock seconds and peak memory of each root pipeline stage, per world (a benchmark, not a test).

For each world of ``--worlds`` (default ``four_rooms``): a temporary copy of the project (its tracked and
untracked-but-not-ignored files, as tests/dvc_repo.py copies it) with params.yaml sized to the world (PRESETS),
then every stage of dvc.yaml in order with ``dvc repro --force --single-item <stage>`` (process start and imports
included; DVC's own time too). Peak memory is the largest resident set of the stage's processes (the stage
script, run by dvc), from getrusage(RUSAGE_CHILDREN) in a fresh wrapper process per stage. A stage that fails is
reported with the end of its error, and the world stops there.

Worlds (params beyond the defaults in PRESETS):
    four_rooms            the default params.yaml (68 states)
    rooms_32x32           layouts/rooms_32x32.txt (1,048 states)
    rooms_100x100         layouts/rooms_100x100.txt (10,040 states)
    <name>                a preset of presets/<name>.yaml (e.g. minigrid_fourrooms, minigrid_doorkey_8x8: gym worlds)

Prints one table: world, S, stage, seconds, peak MB, and each world's total (the sum of the rows: dvc starts once
per stage); then ``whole``: one ``dvc repro --force`` of the whole pipeline in the same copy, timed the same way,
the command a user runs (``--no-whole`` skips it). ``--json PATH`` writes the rows too (the whole run as stage
"whole"). ``--stages a,b``: only those stages (in pipeline order; each needs the outputs of the ones before it,
so start from the first), and ``whole`` is one ``dvc repro --force --single-item a b`` (a smoke run in
tests/test_scripts.py: ``--stages env``).
Usage: python benchmarks/stage_times.py [--worlds four_rooms,rooms_32x32] [--keep DIR] [--stages a,b,...]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from dvc_repo import copy_project  # noqa: E402  (the one way the project is copied for a temp run)

#: params.yaml overrides per world: section -> {key: value}
PRESETS: dict[str, dict[str, dict]] = {
    "four_rooms": {},
    "rooms_32x32": {
        "env": {"name": "file", "layout_file": "layouts/rooms_32x32.txt"},
        "generate": {"steps": 200_000},
        "horde": {"train_goal_fraction": 0.2, "updates": 20_000_000},
    },
    # 201 training goals, 100 scored test goals, no pixel tables, a matrix row per (s, a), and (row, col) features
    # for phi and psi: one-hot features of 10^4 states are S x S floats a table (S x A x S for phi's (s, a) rows)
    "rooms_100x100": {
        "env": {"name": "file", "layout_file": "layouts/rooms_100x100.txt", "observations": False},
        "generate": {"steps": 2_000_000},
        "horde": {"train_goal_fraction": 0.02, "updates": 100_000_000, "test_goals": 100},
        "matrix": {"rows": "distinct"},
        "regress": {"state_features": "coords"},
        "bootstrap": {"state_features": "coords", "goal_features": "coords"},
    },
}
# the presets users run (uvfa preset NAME): presets/<name>.yaml, each a mapping of params sections to overrides
PRESETS.update({p.stem: yaml.safe_load(p.read_text()) for p in sorted((ROOT / "presets").glob("*.yaml"))})
STATES = {
    "four_rooms": 68,
    "rooms_32x32": 1048,
    "rooms_100x100": 10040,
    "minigrid_fourrooms": 1040,
    "minigrid_doorkey_8x8": 426,
}

#: run in a fresh process per stage: its RUSAGE_CHILDREN peak is that stage's (dvc and the stage script)
WRAPPER = (
    "import resource, subprocess, sys; "
    "p = subprocess.run(sys.argv[1:], capture_output=True, text=True); "
    "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); "
    "sys.stderr.write(p.stdout[-2000:] + p.stderr[-2000:]); sys.exit(p.returncode)"
)


def sized_params(world: str) -> dict:
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    for section, values in PRESETS[world].items():
        params.setdefault(section, {}).update(values)
    return params


def timed(world: str, stage: str, cwd: Path, env: dict, command: list[str]):
    """(the finished process, its row: world, states, stage, seconds, peak_mb, ok) of ``command`` run under WRAPPER."""
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", WRAPPER, *command], cwd=cwd, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    peak_mb = int(proc.stdout.split()[-1]) / 1024 if proc.stdout.split() else float("nan")
    row = {"world": world, "states": STATES.get(world, -1), "stage": stage, "seconds": round(seconds, 2)}
    return proc, {**row, "peak_mb": round(peak_mb, 1), "ok": proc.returncode == 0}


def run_world(world: str, keep: Path | None, whole: bool, only: list[str] | None = None) -> list[dict]:
    tmp = Path(tempfile.mkdtemp(prefix=f"stage_times_{world}_")) if keep is None else keep / world
    tmp.mkdir(parents=True, exist_ok=True)
    copy_project(tmp, skip=("experiments/", "pacman/", "reports/experiments/"))
    (tmp / "params.yaml").write_text(yaml.safe_dump(sized_params(world), sort_keys=False))
    dvc = str(Path(sys.executable).parent / "dvc")
    # the copy's own src/ (not whichever checkout the environment's editable install points at), and this
    # environment's python first on PATH: the stages' `python stages/...` even when the environment is not active
    bin_dir = str(Path(sys.executable).parent)
    env = {
        **os.environ,
        "DVC_NO_ANALYTICS": "1",
        "PYTHONPATH": str(tmp / "src"),
        "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
    }
    stages = list(yaml.safe_load((tmp / "dvc.yaml").read_text())["stages"])
    if only is not None:
        stages = [name for name in stages if name in only]
    rows = []
    try:
        for name in stages:
            proc, row = timed(world, name, tmp, env, [dvc, "repro", "--force", "--single-item", "--quiet", name])
            rows.append(row)
            print(
                f"{world:<14} {STATES.get(world, -1):>6} {name:<10} {row['seconds']:>9.2f} {row['peak_mb']:>9.1f}",
                flush=True,
            )
            if proc.returncode != 0:
                print(f"  {name} failed:\n  " + proc.stderr.strip()[-1500:].replace("\n", "\n  "), flush=True)
                break
        total = sum(r["seconds"] for r in rows)
        print(
            f"{world:<14} {STATES.get(world, -1):>6} {'total':<10} {total:>9.2f} {max(r['peak_mb'] for r in rows):>9.1f}"
        )
        if whole and all(r["ok"] for r in rows):
            # the command a user runs: one dvc process for every stage (the rows above start dvc once per stage)
            subset = [] if only is None else ["--single-item", *stages]
            _, row = timed(world, "whole", tmp, env, [dvc, "repro", "--force", "--quiet", *subset])
            rows.append(row)
            print(
                f"{world:<14} {STATES.get(world, -1):>6} {'whole':<10} {row['seconds']:>9.2f} {row['peak_mb']:>9.1f}"
                "  (one dvc repro --force)"
            )
    finally:
        if keep is None:
            shutil.rmtree(tmp, ignore_errors=True)
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worlds", default="four_rooms", help=f"comma-separated, of {', '.join(PRESETS)}")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows here")
    ap.add_argument("--keep", type=Path, default=None, help="run in DIR/<world> and keep it (default: a temp dir)")
    ap.add_argument("--no-whole", action="store_true", help="skip the whole-pipeline run after the per-stage rows")
    ap.add_argument("--stages", default=None, help="comma-separated subset of dvc.yaml's stages (default: all)")
    args = ap.parse_args()
    worlds = [w for w in args.worlds.split(",") if w]
    unknown = [w for w in worlds if w not in PRESETS]
    if unknown:
        ap.error(f"unknown world {unknown[0]!r}; one of {', '.join(PRESETS)}")
    only = None
    if args.stages is not None:
        only = [s for s in args.stages.split(",") if s]
        known = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
        missing = [s for s in only if s not in known]
        if missing or not only:
            ap.error(f"--stages: unknown stage {missing[0]!r}" if missing else "--stages: name at least one stage")
    print(f"{'world':<14} {'S':>6} {'stage':<10} {'seconds':>9} {'peak MB':>9}")
    rows = [row for w in worlds for row in run_world(w, args.keep, not args.no_whole, only)]
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
