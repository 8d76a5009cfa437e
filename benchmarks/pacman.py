"""Wall-clock seconds and peak memory of each Ms Pacman stage with pacman/params.yaml (a benchmark, not a test).

Runs the stages of pacman/dvc.yaml in order, each as `dvc repro [--force] --single-item <stage>`
in pacman/ (a DVC project of its own, so pacman/dvc.lock is updated as by `make pacman`), and prints per
stage: seconds (process start, imports and DVC's hashing included), peak resident memory
(ru_maxrss from wait4 of the dvc process, which covers the stage's python process it waits
for; dvc itself stays near 150 MiB) and the 1-minute load average before and after (the
machine may be shared). Ends with the total and writes the table as JSON with --json.
Usage: python benchmarks/pacman.py [--force] [--json PATH] [--stages a,b,...]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
DVC_FILE = "pacman/dvc.yaml"


def run_stage(dvc: str, stage: str, force: bool) -> tuple[float, int, int]:
    """(seconds, peak RSS in bytes, exit status) of one `dvc repro --single-item` run."""
    cmd = [dvc, "repro", "--single-item", "--quiet", *(["--force"] if force else []), stage]
    env = {
        **os.environ,
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
        "DVC_NO_ANALYTICS": "1",
    }
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT / "pacman", env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return time.perf_counter() - start, usage.ru_maxrss * 1024, proc.returncode  # Linux: ru_maxrss in KiB


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--force", action="store_true", help="rerun stages that are up to date")
    p.add_argument("--json", default=None, help="also write the results to this JSON file")
    p.add_argument("--stages", default=None, help="comma-separated subset, in pipeline order")
    args = p.parse_args()
    stages = list(yaml.safe_load((ROOT / DVC_FILE).read_text())["stages"])
    if args.stages:
        wanted = args.stages.split(",")
        stages = [s for s in stages if s in wanted]
    dvc = str(Path(sys.executable).parent / "dvc")
    rows, total = [], 0.0
    print(f"{'stage':<10} {'seconds':>8} {'peak MiB':>9} {'load before':>11} {'load after':>10}", flush=True)
    for name in stages:
        before = os.getloadavg()[0]
        seconds, peak, rc = run_stage(dvc, name, args.force)
        after = os.getloadavg()[0]
        if rc != 0:
            sys.exit(f"stage {name} failed with exit status {rc}")
        total += seconds
        rows.append(
            {
                "stage": name,
                "seconds": round(seconds, 1),
                "peak_rss_mib": round(peak / 2**20, 1),
                "load_before": round(before, 2),
                "load_after": round(after, 2),
            }
        )
        print(f"{name:<10} {seconds:8.1f} {peak / 2**20:9.1f} {before:11.2f} {after:10.2f}", flush=True)
    peak_all = max((r["peak_rss_mib"] for r in rows), default=0.0)
    print(f"{'total':<10} {total:8.1f} {peak_all:9.1f}")
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {"stages": rows, "total_seconds": round(total, 1), "peak_rss_mib": peak_all, "cpus": os.cpu_count()},
                indent=2,
            )
            + "\n"
        )


if __name__ == "__main__":
    main()
