"""Per-stage DVC bookkeeping cost of a DVC project at two revisions, side by side in one run (a benchmark): what
`dvc repro` and `uvfa ray-repro` pay to record a stage besides running its command.

  python benchmarks/dvc_overhead.py                       # experiments/, 420a1f1 against HEAD, 5 stages, 3 repeats
  python benchmarks/dvc_overhead.py --project pacman --stages 2 --repeats 1 --json overhead.json
  python benchmarks/dvc_overhead.py --before HEAD~1 --after HEAD --stages 10

Each revision gets a detached `git worktree` of this repository in a temp folder (removed at the end): its
committed files only, so the project's dvc.yaml and dvc.lock as committed, and the outs committed to git (the
experiments' `cache: false` files under reports/) but none of the outs kept in the DVC cache (a stage whose outs
or deps are missing in the worktree gets a warning line, and its save skips them). The measuring runs in a fresh
process per revision (this script with an internal flag), in the project's folder there, holding the project's
lock as src/uvfa/cluster/cells.py holds it:

  index build       `Repo(project)` and `repo.index` (dvc.yaml and dvc.lock parsed, stages built, the graph), once
  changed() mean    `Stage.changed()` (stage md5, deps' and outs' status against the lock), mean of --stages stages:
                    the first --stages cells of the `baselines_cell` matrix if the project has it, else its first
                    --stages stages with a command; "first" is the first of them alone (it meets DVC's state db
                    cold, so it hashes the deps' files; the others find their hashes there)
  save() mean       `Stage.save()` (deps and outs hashed into the stage object, nothing written to dvc.lock), mean
                    of the same stages, after their changed()
  lock rewrite      `stage.dvcfile.dump_stages([stage], update_pipeline=False)` for the first of them, the one
                    write of dvc.lock a recorded stage costs (a ruamel.yaml round trip of the whole file), mean of
                    --repeats writes; "byte-identical" says whether the lock is the committed one afterwards (it
                    is when the stage was unchanged); `git diff --stat` of it is printed when it is not
  dvc status        wall seconds of a no-op `dvc status -q` in the project's folder (a process: start and imports
                    included), min and median of --repeats runs, the revisions round robin, after one untimed run
                    each (the state db then warm, as a user's repeated command finds it)

with the dvc.lock's lines and the project's stages. A stage whose changed() is True is not up to date at that
revision (e.g. a dvc.yaml committed before its relock): its changed() stops at the first difference (the stage
md5 when its dep list changed, before any hashing), its save and rewrite are not a no-op's, and a warning says so. Prints a Markdown table, one row per measure, before / after / after÷before; with --json, writes the
numbers there. DVC's state dbs of the worktrees (under its site cache dir) are removed at the end.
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from status import ENV, status  # noqa: E402  (one timing of a no-op `dvc status -q`, benchmarks/status.py's)

MATRIX = "baselines_cell"  # the experiments' biggest sweep: its cells are the stages a relock records most


def git(*args: str, cwd: Path = ROOT) -> str:
    return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=True).stdout.strip()


def measure(project: Path, n: int, repeats: int) -> dict:
    """The in-process numbers of one project (run in a process of its own: ``--_measure``)."""
    from dvc.repo import Repo, lock_repo

    os.chdir(project)
    lock_path = project / "dvc.lock"
    committed = lock_path.read_bytes() if lock_path.exists() else b""
    start = time.perf_counter()
    repo = Repo(os.fspath(project))
    try:
        with lock_repo(repo):  # resets the repo's caches: the index is built inside, as the runner builds it
            stages = list(repo.index.stages)
            repo.index.graph  # noqa: B018  (built once, cached on the index)
            index_s = time.perf_counter() - start
            picked = [s for s in stages if s.name.startswith(f"{MATRIX}@")][:n] or [s for s in stages if s.cmd][:n]
            missing = {
                s.addressing: [str(o) for o in s.outs if not o.exists] + [str(d) for d in s.deps if not d.exists]
                for s in stages
            }
            missing = {name: paths for name, paths in missing.items() if paths}
            changed, changed_s = {}, []
            for s in picked:
                t = time.perf_counter()
                changed[s.addressing] = bool(s.changed())
                changed_s.append(time.perf_counter() - t)
            save_s = []
            for s in picked:
                no_cache_outs = any(not o.use_cache for o in s.outs if not (o.is_metric or o.is_plot))
                gaps = s.addressing in missing
                t = time.perf_counter()
                s.save(allow_missing=gaps, run_cache=not (no_cache_outs or gaps))  # the runner's call
                save_s.append(time.perf_counter() - t)
            dump_s = []
            if picked:
                stage = picked[0]
                for _ in range(repeats):
                    t = time.perf_counter()
                    stage.dvcfile.dump_stages([stage], update_pipeline=False)
                    dump_s.append(time.perf_counter() - t)
        site = repo.site_cache_dir
    finally:
        repo.close()
    return {
        "stages": len(stages),
        "dvc_lock_lines": committed.count(b"\n"),
        "index_s": index_s,
        "picked": [s.addressing for s in picked],
        "changed": changed,
        "changed_s": changed_s,
        "save_s": save_s,
        "dump_stage": picked[0].addressing if picked else None,
        "dump_s": dump_s,
        "lock_identical": lock_path.read_bytes() == committed if lock_path.exists() else None,
        "missing": missing,
        "site_cache_dir": site,
    }


def mean(values: list[float]) -> float | None:
    return statistics.fmean(values) if values else None


def fmt(value: object) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return f"{value:,}"
    return f"{value:.4f}" if value < 10 else f"{value:.2f}"


def ratio(before: object, after: object) -> str:
    numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (before, after))
    return f"{after / before:.2f}" if numbers and before else "-"


def run(args: argparse.Namespace) -> dict:
    revs = {"before": args.before, "after": args.after}
    try:
        commits = {label: git("rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}") for label, rev in revs.items()}
    except subprocess.CalledProcessError as exc:
        sys.exit(f"not a commit of {ROOT}: {exc.cmd[-1].removesuffix('^{commit}')}")
    results: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="uvfa-dvc-overhead-") as tmp:
        trees: dict[str, Path] = {}
        sites: list[str] = []
        try:
            for label, commit in commits.items():
                trees[label] = Path(tmp) / label
                git("worktree", "add", "--quiet", "--detach", str(trees[label]), commit)
            projects = {label: tree / args.project for label, tree in trees.items()}
            for label, project in projects.items():
                if not (project / ".dvc").is_dir() or not (project / "dvc.yaml").is_file():
                    sys.exit(f"{args.project}: not a DVC project with a dvc.yaml at {revs[label]}")
            for label, project in projects.items():
                out = Path(tmp) / f"{label}.json"
                cmd = [sys.executable, str(Path(__file__).resolve()), "--_measure", str(project), "--_out", str(out)]
                cmd += ["--stages", str(args.stages), "--repeats", str(args.repeats)]
                proc = subprocess.run(cmd, env=ENV, capture_output=True, text=True)
                if proc.returncode != 0:
                    sys.exit(f"measuring {args.project} at {revs[label]} failed:\n{proc.stderr[-3000:]}")
                results[label] = json.loads(out.read_text())
                sites.append(results[label]["site_cache_dir"])
                lock = f"{args.project}/dvc.lock".removeprefix("./")
                results[label]["lock_diff_stat"] = git("diff", "--stat", "--", lock, cwd=trees[label])
                git("checkout", "--quiet", "--", lock, cwd=trees[label])  # dvc status sees the committed lock
            for project in projects.values():
                status(project)  # untimed: the state db warm for the timed runs
            runs: dict[str, list[tuple[float, int]]] = {label: [] for label in projects}
            for _ in range(args.repeats):
                for label, project in projects.items():
                    runs[label].append(status(project))
        finally:
            for tree in trees.values():
                subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=ROOT, capture_output=True)
            subprocess.run(["git", "worktree", "prune"], cwd=ROOT, capture_output=True)
            for site in sites:
                shutil.rmtree(site, ignore_errors=True)
    for label, r in results.items():
        seconds = [s for s, _ in runs[label]]
        r.update(
            rev=revs[label],
            commit=commits[label],
            changed_mean_s=mean(r["changed_s"]),
            changed_first_s=r["changed_s"][0] if r["changed_s"] else None,
            save_mean_s=mean(r["save_s"]),
            dump_mean_s=mean(r["dump_s"]),
            status_s=seconds,
            status_min_s=min(seconds),
            status_median_s=statistics.median(seconds),
            status_exit=sorted({c for _, c in runs[label]}),
        )
    return {"project": args.project, "stages_picked": args.stages, "repeats": args.repeats, "revs": results}


ROWS = (
    ("dvc.lock lines", "dvc_lock_lines"),
    ("stages", "stages"),
    ("index build (Repo + repo.index), s", "index_s"),
    ("stage.changed(), mean s", "changed_mean_s"),
    ("stage.changed(), first stage s", "changed_first_s"),
    ("stage.save(), mean s", "save_mean_s"),
    ("lock rewrite (dump_stages, 1 stage), mean s", "dump_mean_s"),
    ("dvc.lock byte-identical after the rewrite", "lock_identical"),
    ("`dvc status -q`, min s", "status_min_s"),
    ("`dvc status -q`, median s", "status_median_s"),
)


def report(result: dict) -> None:
    b, a = result["revs"]["before"], result["revs"]["after"]
    print(
        f"DVC bookkeeping per stage, project {result['project']}: before {b['rev']} ({b['commit'][:12]}), "
        f"after {a['rev']} ({a['commit'][:12]}); {result['repeats']} repeats"
    )
    for label, r in result["revs"].items():
        print(f"{label}: stages timed: {', '.join(r['picked']) or 'none'}; lock rewritten for {r['dump_stage']}")
        for name in r["picked"]:
            if name in r["missing"]:
                print(
                    f"warning: {label}: {name}: missing in the worktree (not committed to git): "
                    f"{', '.join(r['missing'][name])}; its save() skipped them"
                )
        others = sorted(set(r["missing"]) - set(r["picked"]))
        if others:
            print(f"note: {label}: {len(others)} other stages have outs or deps missing in the worktree")
        stale = [name for name, changed in r["changed"].items() if changed]
        if stale:
            print(
                f"warning: {label}: changed() is True for {', '.join(stale)} (not up to date at {r['rev']}: "
                "changed() stops at the first difference, and save() and the rewrite are not a no-op's)"
            )
        if r["lock_identical"] is False:
            print(f"warning: {label}: dvc.lock differs after the rewrite: {r['lock_diff_stat'] or '(no diff)'}")
        if r["status_exit"] != [0]:
            print(f"warning: {label}: dvc status -q exited {r['status_exit']} (not up to date in the worktree)")
    print()
    print("| measure | before | after | after÷before |")
    print("| --- | ---: | ---: | ---: |")
    for title, key in ROWS:
        print(f"| {title} | {fmt(b[key])} | {fmt(a[key])} | {ratio(b[key], a[key])} |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--before", default="420a1f1", help="the first revision (default: 420a1f1, file-by-file deps)")
    p.add_argument("--after", default="HEAD", help="the second revision (default: HEAD)")
    p.add_argument("--project", default="experiments", help="the DVC project's folder in the repository")
    p.add_argument("--stages", type=int, default=5, help="stages timed for changed() and save()")
    p.add_argument("--repeats", type=int, default=3, help="lock rewrites and timed `dvc status -q` runs")
    p.add_argument("--json", help="write the numbers there")
    p.add_argument("--_measure", help=argparse.SUPPRESS)  # internal: the measuring process of one worktree
    p.add_argument("--_out", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.stages < 1 or args.repeats < 1:
        p.error("--stages and --repeats must be at least 1")
    if args._measure:
        Path(args._out).write_text(json.dumps(measure(Path(args._measure), args.stages, args.repeats)))
        return
    result = run(args)
    report(result)
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
