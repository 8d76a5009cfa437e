"""A temp copy of the project for end-to-end DVC tests, and running dvc in it."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def project_files() -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=ROOT,
        capture_output=True,
        check=True,
    ).stdout.decode()
    return [p for p in out.split("\0") if p and ((ROOT / p).is_file() or (ROOT / p).is_symlink())]


def _run_dvc(repo: Path, args: tuple[str, ...]) -> subprocess.CompletedProcess:
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}", "DVC_NO_ANALYTICS": "1"}
    return subprocess.run([str(BIN / "dvc"), *args], cwd=repo, env=env, capture_output=True, text=True)


def dvc(repo: Path, *args: str) -> str:
    proc = _run_dvc(repo, args)
    assert proc.returncode == 0, f"dvc {' '.join(args)} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout + proc.stderr


def dvc_fails(repo: Path, *args: str) -> str:
    """The output of a dvc command that must fail (its exit status is not 0)."""
    proc = _run_dvc(repo, args)
    assert proc.returncode != 0, f"dvc {' '.join(args)} should have failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout + proc.stderr


def ran(output: str) -> list[str]:
    return re.findall(r"Running stage '(?:[^':]*:)?([^']+)'", output)


#: The stage of every dvc.yaml that checks its params file whole (stages/check_params.py): every edit of the file
#: reruns it.
CHECK = "check_params"


def unknown_section_fails_repro(project: Path, section: str, expect: tuple[str, ...]) -> None:
    """Append the unknown ``section`` to ``project``'s params.yaml (up to date first): the next ``dvc repro`` fails
    in the params check alone, with one ``error:`` line holding every string of ``expect``; with the file restored,
    ``dvc repro`` runs nothing. Without the check, DVC said 'Data and pipelines are up to date'."""
    path = project / "params.yaml"
    text = path.read_text()
    dvc(project, "repro")
    path.write_text(f"{text}{section}:\n  seed: 1\n")
    try:
        out = dvc_fails(project, "repro")
        assert ran(out) == [CHECK], out
        (line,) = [x for x in out.splitlines() if x.startswith("error:")]
        for part in expect:
            assert part in line, f"{part!r} not in {line!r}"
    finally:
        path.write_text(text)
    assert ran(dvc(project, "repro")) == []  # the file as DVC recorded it


def ran_after_params_edit(output: str) -> list[str]:
    """The stages a ``dvc repro`` after an edit of params.yaml ran, in order, besides the params check (which such
    an edit always reruns, once)."""
    stages = ran(output)
    assert stages.count(CHECK) == 1, f"{CHECK} should rerun once after a params edit, ran: {stages}"
    return [s for s in stages if s != CHECK]


def copy_project(dst: Path, skip: tuple[str, ...] = ()) -> Path:
    """The tracked and untracked-but-not-ignored files of the project, copied to ``dst`` (a git repo of its own);
    paths that start with one of ``skip`` are left out."""
    for rel in project_files():
        if rel.startswith(skip):
            continue
        target = dst / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        if (ROOT / rel).is_symlink():  # a sub-project's src link (uvfa.pipeline.contract.src_link): a link again
            target.symlink_to(os.readlink(ROOT / rel))
        else:
            shutil.copy2(ROOT / rel, target)
    subprocess.run(["git", "init", "-q"], cwd=dst, check=True)
    return dst


def trim_experiments(repo: Path, keep: tuple[str, ...]) -> Path:
    """Leave only the stages ``keep`` (exactly as committed) in the copy's experiments/dvc.yaml, and no lock.

    The same cells, without DVC parsing 100 stages and rewriting the 22,000-line experiments/dvc.lock for each
    stage it runs (about 10 s a write on a 2-core machine)."""
    import yaml

    exp = repo / "experiments"
    stages = yaml.safe_load((exp / "dvc.yaml").read_text())["stages"]
    (exp / "dvc.yaml").write_text(yaml.safe_dump({"stages": {k: stages[k] for k in keep}}, sort_keys=False))
    (exp / "dvc.lock").unlink()
    return repo
