"""Wall time of a no-op `dvc status` of the three DVC projects (root, experiments/, pacman/) side by side in one run,
on a fresh clone of the repository (a benchmark).

  python benchmarks/status.py                                  # this repository's committed HEAD, 5 repeats
  python benchmarks/status.py --repeats 3 --json status.json
  python benchmarks/status.py --source https://github.com/OWNER/uvfa --projects .,experiments

It makes a `git clone --quiet` of --source (default: the repository this script lies in; a local path clones its
committed HEAD, not the working tree: what a user's fresh clone holds) into a temp folder, and times `dvc status -q`
in each project's folder there. A fresh clone has no DVC state db, so the first run of each project ("cold") pays
for hashing its files afresh, as a user's first command does; then --repeats runs more, alternating the projects
round robin so that all of them see the same machine load, give min and median seconds. The ratio is each project's
median over the root's.

`dvc status -q` exits 1 when something changed (in a fresh clone, outputs kept only in the DVC cache are missing):
such a project gets a warning line, since its time is then not a no-op's, but the run goes on. Prints a Markdown
table (stages and lines of each project's dvc.lock beside the times) and, with --json, writes the same there.

--projects: comma-separated project folders relative to the clone (tests/test_scripts.py times only `.`).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
DVC = str(Path(sys.executable).parent / "dvc")
ENV = {**os.environ, "DVC_NO_ANALYTICS": "1"}
PROJECTS = (".", "experiments", "pacman")
Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml: experiments/dvc.lock is 60,000 lines


def status(cwd: Path) -> tuple[float, int]:
    """(wall seconds, exit status) of one `dvc status -q` in ``cwd``; exits if dvc failed (not 0 or 1)."""
    start = time.perf_counter()
    proc = subprocess.run([DVC, "status", "-q"], cwd=cwd, env=ENV, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if proc.returncode not in (0, 1):
        sys.exit(f"dvc status -q in {cwd} exited {proc.returncode}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return seconds, proc.returncode


def lock_size(project: Path) -> tuple[int, int]:
    """(stages, lines) of the project's dvc.lock; (0, 0) when it has none."""
    path = project / "dvc.lock"
    if not path.exists():
        return 0, 0
    text = path.read_text()
    return len((yaml.load(text, Loader=Loader) or {}).get("stages") or {}), text.count("\n")


def forget_state(projects: list[Path]) -> None:
    """Remove the DVC state dbs the runs left under the site cache dir (/var/tmp/dvc/repo/<hash of the path>)."""
    from dvc.repo import Repo

    for path in projects:
        try:
            with Repo(str(path)) as repo:
                site = repo.site_cache_dir
        except Exception:  # tidying only: a db left behind costs disk, not correctness
            continue
        shutil.rmtree(site, ignore_errors=True)


def fmt(value: float | None, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=5, help="timed runs per project after the cold one")
    p.add_argument("--source", default=str(ROOT), help="the repository to clone: a path or URL (default: this one)")
    p.add_argument("--projects", default=",".join(PROJECTS), help="comma-separated project folders in the clone")
    p.add_argument("--json", help="write the results there")
    args = p.parse_args()
    names = [n.strip() for n in args.projects.split(",") if n.strip()]
    if args.repeats < 1 or not names:
        p.error("--repeats must be at least 1 and --projects name at least one folder")

    with tempfile.TemporaryDirectory(prefix="uvfa-status-") as tmp:
        clone = Path(tmp) / "clone"
        subprocess.run(["git", "clone", "--quiet", args.source, str(clone)], check=True)
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=clone, capture_output=True, text=True, check=True
        ).stdout.strip()
        folders = {name: clone / name for name in names}
        for name, folder in folders.items():
            if not (folder / ".dvc").is_dir():
                sys.exit(f"{name}: not a DVC project in the clone of {args.source}")
        sizes = {name: lock_size(folder) for name, folder in folders.items()}
        try:
            cold = {name: status(folder) for name, folder in folders.items()}
            runs: dict[str, list[tuple[float, int]]] = {name: [] for name in names}
            for _ in range(args.repeats):
                for name, folder in folders.items():
                    runs[name].append(status(folder))
        finally:
            forget_state(list(folders.values()))

    rows = []
    for name in names:
        seconds = [s for s, _ in runs[name]]
        codes = sorted({cold[name][1], *(c for _, c in runs[name])})
        stages, lines = sizes[name]
        rows.append(
            {
                "project": name,
                "stages": stages,
                "dvc_lock_lines": lines,
                "cold_s": round(cold[name][0], 4),
                "min_s": round(min(seconds), 4),
                "median_s": round(statistics.median(seconds), 4),
                "up_to_date": codes == [0],
                "exit_statuses": codes,
            }
        )
    root = next((r["median_s"] for r in rows if r["project"] == "."), None)
    for row in rows:
        row["ratio_to_root"] = round(row["median_s"] / root, 3) if root else None

    print(f"no-op `dvc status -q`, fresh clone of {args.source} at {commit[:12]}, cold run then {args.repeats} each")
    for row in rows:
        if not row["up_to_date"]:
            print(
                f"warning: {row['project']}: dvc status -q exited {row['exit_statuses']} (not up to date in the clone: "
                "its time is not a no-op's)"
            )
    print()
    print("| project | stages | dvc.lock lines | cold s | min s | median s | ratio to root |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        print(
            f"| {r['project']} | {r['stages']} | {r['dvc_lock_lines']:,} | {fmt(r['cold_s'])} | {fmt(r['min_s'])} "
            f"| {fmt(r['median_s'])} | {fmt(r['ratio_to_root'], 2)} |"
        )
    if args.json:
        result = {"source": args.source, "commit": commit, "repeats": args.repeats, "projects": rows}
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
