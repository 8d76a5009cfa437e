"""Wall-clock seconds of each pipeline stage with the current params.yaml (a benchmark, not a test).

Runs every stage of dvc.yaml in order with `dvc repro --force --single-item <stage>` and prints
the seconds each took (process start and torch import included), then the total.
Usage: python benchmarks/stage_times.py
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    stages = list(yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"])
    dvc = str(Path(sys.executable).parent / "dvc")
    total = 0.0
    print(f"{'stage':<10} {'seconds':>8}")
    for name in stages:
        start = time.perf_counter()
        subprocess.run(
            [dvc, "repro", "--force", "--single-item", "--quiet", name], cwd=ROOT, check=True, stdout=subprocess.DEVNULL
        )
        seconds = time.perf_counter() - start
        total += seconds
        print(f"{name:<10} {seconds:8.2f}")
    print(f"{'total':<10} {total:8.2f}")


if __name__ == "__main__":
    main()
