"""Wall time of one experiment's cells: a sequential `dvc repro --force` against `uvfa ray-repro --force` on a local
Ray with --workers CPUs, side by side in one run, each in its own temp copy of the project.

  python benchmarks/cells.py                                   # fig8_extrapolation: 10 cells of ~30 s, 2 workers
  python benchmarks/cells.py --experiment fig6_sparsity --trimmed

--trimmed: the copies' experiments/dvc.yaml holds only that experiment's stages and no dvc.lock. DVC then neither
parses 100 stages nor rewrites the 22,000-line lock for each stage (about 10 s a write on a 2-core machine), so the
ratio is Ray's parallelism alone. Without it the copies are the project as committed, the cost a user pays.
Afterwards both copies must hold byte-identical outputs and dvc.lock (exit status 1 if not). Prints a table and,
with --json, writes it there.

--set SECTION.KEY=VALUE (repeatable; VALUE is YAML) changes experiments/params.yaml in both copies, e.g. a smaller
sweep (tests/test_scripts.py: --experiment fig5_rank --trimmed --set fig5_rank.ranks=[1] ...).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
sys.path.insert(0, str(ROOT / "tests"))
from dvc_repo import copy_project, trim_experiments  # noqa: E402  (the one way the project is copied for a temp run)


def copy(dst: Path, experiment: str, trimmed: bool, changes: list[tuple[str, str, object]]) -> Path:
    copy_project(dst)
    if changes:
        path = dst / "experiments/params.yaml"
        params = yaml.safe_load(path.read_text())
        for section, key, value in changes:
            params[section][key] = value
        path.write_text(yaml.safe_dump(params, sort_keys=False))
    return trim_experiments(dst, (f"{experiment}_cell", experiment)) if trimmed else dst


def change(text: str) -> tuple[str, str, object]:
    """``SECTION.KEY=VALUE`` -> (section, key, the YAML value)."""
    name, sep, value = text.partition("=")
    section, dot, key = name.partition(".")
    if not (sep and dot and section and key):
        raise argparse.ArgumentTypeError(f"expected SECTION.KEY=VALUE, got {text!r}")
    return section, key, yaml.safe_load(value)


def timed(cmd: list[str], cwd: Path) -> tuple[float, str]:
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}", "DVC_NO_ANALYTICS": "1"}
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return seconds, proc.stdout + proc.stderr


def files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--experiment", default="fig8_extrapolation")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--trimmed", action="store_true", help="only the experiment's stages, no lock (see above)")
    p.add_argument("--json", help="write the results there")
    p.add_argument(
        "--set", type=change, action="append", default=[], metavar="SECTION.KEY=VALUE", help="a param of the copies"
    )
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        seq = copy(Path(tmp) / "sequential", args.experiment, args.trimmed, args.set)
        par = copy(Path(tmp) / "ray", args.experiment, args.trimmed, args.set)
        t_seq, out_seq = timed([str(BIN / "dvc"), "repro", "--force", args.experiment], seq / "experiments")
        cmd = [str(BIN / "uvfa"), "ray-repro", "-C", "experiments", "--force", "--workers", str(args.workers)]
        t_ray, out_ray = timed([*cmd, args.experiment], par)
        stages = re.findall(r"Running stage '([^']+)'", out_seq)
        cell_s = [float(x) for x in re.findall(r": ran in ([0-9.]+) s on", out_ray)]
        outs = f"reports/experiments/{args.experiment}"
        same_outs = files(seq / outs) == files(par / outs)
        same_lock = (seq / "experiments/dvc.lock").read_bytes() == (par / "experiments/dvc.lock").read_bytes()
    result = {
        "experiment": args.experiment,
        "stages": len(stages),
        "trimmed": args.trimmed,
        "workers": args.workers,
        "sequential_dvc_repro_s": round(t_seq, 2),
        "ray_repro_s": round(t_ray, 2),
        "speedup": round(t_seq / t_ray, 3),
        "ray_stage_seconds_sum": round(sum(cell_s), 2),
        "ray_stage_seconds_max": round(max(cell_s), 2),
        "outputs_identical": same_outs,
        "dvc_lock_identical": same_lock,
        "cpus": os.cpu_count(),
    }
    width = max(map(len, result))
    for key, value in result.items():
        print(f"{key:<{width}}  {value}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    if not (same_outs and same_lock):
        sys.exit(1)


if __name__ == "__main__":
    main()
