"""CPU seconds of a no-op `dvc repro` of the project beside a trivial pipeline of as many stages (a benchmark).

The project's pipeline must be up to date first (`make repro`). The trivial pipeline is built in a
temporary git repo: the same number of stages, each `cp` of a one-line file, one dep and one out.
Each no-op `dvc repro` runs `--repeats` times, alternating project and trivial so that both see the
same machine load; the CPU time (user + system of the dvc process) is what is compared.

  python benchmarks/noop_repro.py [--repeats 7] [--project DIR]

--project: another DVC project, up to date, in place of this repository (tests/test_scripts.py points it at a
trivial one).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
DVC = str(Path(sys.executable).parent / "dvc")
ENV = {
    **os.environ,
    "DVC_NO_ANALYTICS": "1",
    "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
}


def cpu_of(cmd: list[str], cwd: Path) -> tuple[float, float, str]:
    """(CPU seconds, wall seconds, output) of one run of ``cmd``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, env=ENV, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), wall, proc.stdout + proc.stderr


def trivial_pipeline(folder: Path, n: int) -> None:
    subprocess.run(["git", "init", "-q"], cwd=folder, check=True)
    subprocess.run([DVC, "init", "-q"], cwd=folder, env=ENV, check=True)
    (folder / "in.txt").write_text("x\n")
    stages, prev = {}, "in.txt"
    for i in range(n):
        out = f"out{i}.txt"
        stages[f"s{i}"] = {"cmd": f"cp {prev} {out}", "deps": [prev], "outs": [out]}
        prev = out
    (folder / "dvc.yaml").write_text(yaml.safe_dump({"stages": stages}, sort_keys=False))
    subprocess.run([DVC, "repro", "-q"], cwd=folder, env=ENV, check=True, capture_output=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--project", type=Path, default=ROOT, help="the DVC project to time (default: this repository)")
    args = p.parse_args()
    n = len(yaml.safe_load((args.project / "dvc.yaml").read_text())["stages"])
    with tempfile.TemporaryDirectory() as tmp:
        trivial = Path(tmp)
        trivial_pipeline(trivial, n)
        runs = {"project": [], "trivial": []}
        for _ in range(args.repeats):
            for name, cwd in (("project", args.project), ("trivial", trivial)):
                cpu, wall, out = cpu_of([DVC, "repro"], cwd)
                if "Running stage" in out:
                    sys.exit(
                        f"{name}: `dvc repro` ran a stage; bring the pipeline up to date first (make repro)\n{out}"
                    )
                runs[name].append((cpu, wall))
    print(f"no-op `dvc repro`, {n} stages, median of {args.repeats} runs each (CPU = user + system)")
    print(f"{'pipeline':<10} {'CPU s':>7} {'wall s':>7}")
    med = {}
    for name, values in runs.items():
        med[name] = statistics.median(c for c, _ in values)
        print(f"{name:<10} {med[name]:7.3f} {statistics.median(w for _, w in values):7.3f}")
    print(f"ratio project / trivial (CPU): {med['project'] / med['trivial']:.2f}")


if __name__ == "__main__":
    main()
