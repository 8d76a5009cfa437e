"""Compare the metrics a run wrote with the committed ones, within a tolerance (`make verify`).

  python scripts/verify.py [--rtol 1e-6] [--atol 1e-9] [--rev HEAD]

For every metrics file dvc.yaml declares, every number in the working tree must lie within
atol + rtol * |committed| of the number committed at --rev. With the kernel pins of stages/_common.py
a fresh clone reproduces the committed bytes exactly (then this passes trivially); this is the
check to run where it does not, for example on a CPU without AVX2, where the pins cannot hold.
Exit status 1 lists each number out of tolerance.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def numbers(obj, prefix: str = "") -> dict[str, float]:
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            out.update(numbers(v, f"{prefix}{k}."))
        return out
    if isinstance(obj, (int, float)) and not isinstance(obj, bool):
        return {prefix.rstrip("."): float(obj)}
    return {}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rtol", type=float, default=1e-6)
    p.add_argument("--atol", type=float, default=1e-9)
    p.add_argument("--rev", default="HEAD")
    args = p.parse_args()
    spec = yaml.safe_load((ROOT / "dvc.yaml").read_text())
    paths = [
        m if isinstance(m, str) else next(iter(m)) for s in spec["stages"].values() for m in s.get("metrics") or []
    ]
    bad, checked = [], 0
    for path in paths:
        committed = subprocess.run(["git", "show", f"{args.rev}:{path}"], cwd=ROOT, capture_output=True, text=True)
        if committed.returncode != 0:
            bad.append(f"{path}: not committed at {args.rev}")
            continue
        if not (ROOT / path).is_file():
            bad.append(f"{path}: missing (run make repro)")
            continue
        old, new = numbers(json.loads(committed.stdout)), numbers(json.loads((ROOT / path).read_text()))
        for key in sorted(set(old) | set(new)):
            checked += 1
            a, b = old.get(key), new.get(key)
            if a is None or b is None or not math.isclose(a, b, rel_tol=args.rtol, abs_tol=args.atol):
                bad.append(f"{path}: {key} committed {a}, now {b}")
    for line in bad:
        print(line)
    print(
        f"verify: {checked} numbers in {len(paths)} metrics files, {len(bad)} outside "
        f"atol {args.atol} + rtol {args.rtol}"
    )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
