"""Rewrite the code deps of every stage of every dvc.yaml to exactly what its script imports.

A stage's code deps (``src/uvfa/...`` and ``stages/...``) are the transitive import closure of its script
(tests/test_dvc_contract.py's rule (b), computed by :func:`uvfa.pipeline.contract.required_deps`); this
rewrites those lines in place and leaves every other line (comments, data deps, params) as it stands. Every
project lists the packages it imports as folders (``src/uvfa/core``), plus the files outside any package; a
sub-project (experiments/, pacman/) reaches them through its ``src`` link (a committed symlink to ``../src``), so
that its own .dvcignore (``__pycache__/``) applies to them: DVC applies a project's .dvcignore only inside the
project, and a folder dep ``../src/uvfa/core`` would change whenever Python writes bytecode beside a module.

Usage: ``python scripts/sync_deps.py`` (rewrite), ``python scripts/sync_deps.py --check`` (exit 1 if any would change).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path

import yaml

from uvfa.pipeline import contract

ROOT = Path(__file__).resolve().parents[1]
STAGE = re.compile(r"^  ([A-Za-z0-9_]+):\s*$")
ITEM = re.compile(r"^(\s+)- (.+?)\s*$")
#: a stage's deps list, perhaps a YAML anchor (``deps: &id001``) that other stages' ``deps: *id001`` share: the
#: anchored list is rewritten, and so are its aliases (the same cell script, the same closure)
DEPS = re.compile(r"^    deps:(\s+&\S+)?\s*$")


def code_deps(dvc_file: Path, entry: dict) -> list[str]:
    """The code deps a stage must list, as written in ``dvc_file`` (relative to its folder), sorted."""
    needed = contract.required_deps(contract.script_of(dvc_file, entry))
    base = contract.wdir_of(dvc_file, entry)
    src = ROOT / "src" / "uvfa"
    paths = set()  # package folders, plus the files outside any package
    for p in needed:
        rel = p.relative_to(src).parts if src in p.parents else None
        paths.add(src / rel[0] if rel and len(rel) > 1 else p)
    link = contract.src_link(dvc_file.parent)  # ROOT / "src" itself for the root project
    return sorted(
        os.path.relpath(link / p.relative_to(ROOT / "src"), base)
        if ROOT / "src" in p.parents
        else os.path.relpath(p, base)
        for p in paths
    )


def is_code(dep: str, dvc_file: Path) -> bool:
    path = (dvc_file.parent / dep).resolve()
    return not dep.startswith("$") and (ROOT / "src" in path.parents or path.parent == ROOT / "stages")


def sync(dvc_file: Path) -> str:
    """The text of ``dvc_file`` with each stage's code deps replaced by its import closure."""
    entries = yaml.safe_load(dvc_file.read_text())["stages"]
    lines = dvc_file.read_text().splitlines(keepends=True)
    out, stage, in_deps, written = [], None, False, False
    for line in lines:
        m = STAGE.match(line)
        if m:
            stage, in_deps = m.group(1), False
        elif stage and DEPS.match(line):
            in_deps, written = True, False
            out.append(line)
            continue
        elif in_deps and not ITEM.match(line):
            in_deps = False
        if in_deps:
            indent, dep = ITEM.match(line).groups()
            if is_code(dep, dvc_file):
                if not written:
                    out.extend(f"{indent}- {d}\n" for d in code_deps(dvc_file, entries[stage]))
                    written = True
                continue
        out.append(line)
    return "".join(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="change nothing; exit 1 if a file is out of step")
    args = p.parse_args()
    stale = []
    for dvc_file in (ROOT / rel for rel in contract.DVC_FILES):
        text = sync(dvc_file)
        if text != dvc_file.read_text():
            stale.append(dvc_file.relative_to(ROOT).as_posix())
            if not args.check:
                dvc_file.write_text(text)
    verb = "out of step" if args.check else "rewritten"
    print(f"{verb}: {', '.join(stale)}" if stale else "every dvc.yaml's code deps are its stages' import closures")
    sys.exit(1 if stale and args.check else 0)


if __name__ == "__main__":
    main()
