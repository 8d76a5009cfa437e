"""What `make repro` produced: the headline metrics of the root pipeline and where its figures and tables are.

  python scripts/summary.py [--dvc-yaml dvc.yaml]

Not a DVC stage: it reads the metrics and outs that dvc.yaml declares (nothing else) and prints them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import yaml
from verify import numbers  # scripts/ is on sys.path when a script here runs


def declared(spec: dict, key: str) -> list[str]:
    paths = []
    for stage in spec.get("stages", {}).values():
        for item in stage.get(key) or []:
            paths.append(item if isinstance(item, str) else next(iter(item)))
    return paths


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dvc-yaml", default="dvc.yaml")
    args = p.parse_args()
    root = Path(args.dvc_yaml).resolve().parent
    spec = yaml.safe_load(Path(args.dvc_yaml).read_text())
    print("\nuvfa: results of the pipeline (dvc.yaml)")
    for path in declared(spec, "metrics"):
        file = root / path
        if not file.is_file():
            print(f"  {path}: missing (run dvc repro)")
            continue
        values = numbers(json.loads(file.read_text()))
        shown = {k: v for k, v in values.items() if "policy_quality" in k or k.endswith("mse") or k.endswith("rmse")}
        print(f"  {path}")
        for k, v in shown.items():
            print(f"    {k:<28} {v:.4f}")
    outs = [o for o in declared(spec, "outs") if o.endswith((".png", ".csv"))]
    print("  figures and tables: " + ", ".join(sorted(outs)))
    print("  data (Parquet, MCAP): data/   models: models/   compare runs: dvc metrics show, dvc plots show")
    return 0


if __name__ == "__main__":
    sys.exit(main())
