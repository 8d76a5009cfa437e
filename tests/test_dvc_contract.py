"""The pipeline contract, for every stage of every dvc.yaml in the repository.

(a) the params a stage lists are exactly the ``section.key`` names its script reads (learned by a
    params probe: the script runs until ``uvfa.pipeline.params.params_done()`` with UVFA_PARAMS_PROBE set);
(b) its deps cover the transitive closure of the project modules (``src/uvfa``, ``stages/``) that the
    script imports, imports inside functions included, and the data files those modules read;
(c) every path in its ``cmd`` is a declared dep or out, every data dep and out is named in the cmd
    (paths live in dvc.yaml only), and the script gives its path options no defaults;
(d) a stage depends on a layout file exactly when a ``layout_file`` param it lists names it (never on the folder).

Also: every stage imports ``_common`` first, and the kernel pins are in force in a stage process.
Run ``python tests/test_dvc_contract.py`` to print each stage's import closure (what deps must cover). The closure
and the reading of a stage's dvc.yaml entry are :mod:`uvfa.pipeline.contract`'s, as the check inside a stage is.
"""

from __future__ import annotations

import ast
import json
import os
import runpy
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from uvfa.core.errors import ConfigError
from uvfa.pipeline import contract
from uvfa.pipeline.contract import (
    DATA,
    command,
    covered,
    declared_params,
    declared_paths,
    first_item,
    module_file,
    required_deps,
    script_of,
    src_link,
    wdir_of,
)
from uvfa.pipeline.params import LOADED

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
STAGES = ROOT / "stages"
sys.path.insert(0, str(STAGES))
import _common  # noqa: E402  (the kernel pins)

LAYOUTS = ROOT / "layouts"
DVC_FILES = sorted(
    p for p in ROOT.glob("**/dvc.yaml") if not any(part.startswith(".") for part in p.relative_to(ROOT).parts)
)
#: Options whose value is not a path of the stage's deps or outs: --divergence is written only when the
#: bootstrap stage fails (DVC then records nothing), so it cannot be a declared out.
#: The factorise stage's names of what differs between the root and the Ms Pacman pipelines are not paths either.
NOT_PATHS = {"--params", "--value", "--split", "--divergence"} | {
    "--sections",
    "--stage-name",
    "--state-column",
    "--goal-column",
    "--t-description",
    "--state-description",
    "--goal-description",
    "--goals-key",
    "--energy-key",
}


def stage_definitions() -> list[tuple[Path, str, dict]]:
    found = []
    for file in DVC_FILES:
        for name, entry in (yaml.safe_load(file.read_text()).get("stages") or {}).items():
            found.append((file, name, entry))
    return found


CASES = stage_definitions()
IDS = [f"{file.relative_to(ROOT).as_posix()}:{name}" for file, name, _ in CASES]


# --- (b) the import closure (uvfa.pipeline.contract.required_deps, from the AST) ---------------------


def test_data_files_of_modules_are_known():
    """A module that locates files beside itself must be listed in DATA, or (b) would miss what it reads."""
    for path in sorted((SRC / "uvfa").rglob("*.py")):
        text = path.read_text()
        if "__file__" in text or "importlib.resources" in text:
            assert path.relative_to(ROOT).as_posix() in DATA, f"{path}: reads files beside itself; add them to DATA"


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_deps_cover_the_import_closure(case):
    file, name, entry = case
    deps, _ = declared_paths(entry, file, ROOT, first_item(file, entry))
    missing = sorted(
        p.relative_to(ROOT).as_posix() for p in required_deps(script_of(file, entry)) if not covered(p, deps)
    )
    assert not missing, f"{file.relative_to(ROOT)}: stage '{name}' imports or reads, without declaring: {missing}"
    # and no more than that: a package folder is declared only when the stage imports a module of it
    needed = required_deps(script_of(file, entry))
    extra = sorted(
        d.relative_to(ROOT).as_posix()
        for d in deps
        if SRC / "uvfa" in d.parents and not any(d == p or d in p.parents for p in needed)
    )
    assert not extra, f"{file.relative_to(ROOT)}: stage '{name}' declares package folders it does not import: {extra}"


# --- (a) params: what the script reads, by a probe -------------------------------------------------


def probe(file: Path, entry: dict, tmp_path: Path, monkeypatch) -> dict[str, list[str]]:
    """params file (relative to the repo) -> section.key names the stage reads before params_done()."""
    argv = command(file, entry)
    out = tmp_path / "probe.json"
    monkeypatch.chdir(wdir_of(file, entry))
    monkeypatch.setenv("UVFA_PARAMS_PROBE", str(out))
    monkeypatch.delenv("DVC_STAGE", raising=False)
    monkeypatch.setattr(sys, "argv", argv)
    LOADED.clear()
    try:
        runpy.run_path(argv[0], run_name="__main__")
    except SystemExit as exc:
        pytest.fail(f"the params probe of {' '.join(argv)} exited with {exc.code}")
    assert out.is_file(), f"{argv[0]}: never reached params_done()"
    read = json.loads(out.read_text())
    return {os.path.relpath((wdir_of(file, entry) / p).resolve(), ROOT): keys for p, keys in read.items()}


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_params_listed_are_the_params_read(case, tmp_path, monkeypatch):
    file, name, entry = case
    read = probe(file, entry, tmp_path, monkeypatch)
    listed = declared_params(entry, file, ROOT)
    assert {f: sorted(k) for f, k in listed.items()} == read, (
        f"{file.relative_to(ROOT)}: stage '{name}' lists params {listed} but reads {read}"
    )


# --- (d) data folders: a layout file is a dep exactly when a param the stage lists names it ----------


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_layout_deps_are_the_files_its_params_name(case):
    """Like imports: a stage depends on the layout file that a ``layout_file`` param it lists names (dvc.yaml
    interpolates ``${section.layout_file}``), and on no other file or folder of layouts/, so that adding a layout
    leaves every stage up to date."""
    file, name, entry = case
    deps, _ = declared_paths(entry, file, ROOT, first_item(file, entry))
    listed = declared_params(entry, file, ROOT)
    named = set()
    for params_file, keys in listed.items():
        values = yaml.safe_load((ROOT / params_file).read_text())
        for key in keys:
            section, _, field = key.partition(".")
            if field == "layout_file":
                named.add((ROOT / params_file).parent.joinpath(values[section][field]).resolve())
    declared = {d for d in deps if d == LAYOUTS or LAYOUTS in d.parents}
    where = f"{file.relative_to(ROOT)}: stage '{name}'"
    assert declared == named, f"{where} depends on {sorted(declared)} of layouts/, its params name {sorted(named)}"
    assert all(p.is_file() for p in named), f"{where}: its layout_file names no file: {sorted(named)}"


# --- (c) paths: named once, in dvc.yaml ------------------------------------------------------------


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_cmd_paths_are_deps_or_outs(case):
    file, name, entry = case
    item = first_item(file, entry)
    deps, outs = declared_paths(entry, file, ROOT, item)
    wdir = wdir_of(file, entry)
    argv = command(file, entry)
    named = set()
    for flag, value in zip(argv[1:], argv[2:]):
        if flag.startswith("--") and flag not in NOT_PATHS and not value.startswith("--"):
            path = (wdir / value).resolve()
            named.add(path)
            inside = path in deps | outs or any(path in o.parents for o in outs)
            assert inside, f"stage '{name}': {flag} {value} is neither a dep nor an out (nor a folder of outs)"
    code = required_deps(script_of(file, entry))
    for path in sorted(deps | outs):
        if path in code or path.suffix == ".py" or SRC / "uvfa" in path.parents or LAYOUTS in path.parents:
            continue  # code, and the layout file a param names (test_layout_deps_are_the_files_its_params_name)
        assert any(path == n or n in path.parents for n in named), (
            f"stage '{name}': {path.relative_to(ROOT)} is declared but not passed in the cmd (paths live in dvc.yaml)"
        )


@pytest.mark.parametrize(
    "script", sorted(p for p in STAGES.glob("*.py") if not p.name.startswith("_")), ids=lambda p: p.name
)
def test_stage_scripts_import_common_first_and_default_no_paths(script):
    tree = ast.parse(script.read_text())
    imports = [
        n
        for n in tree.body
        if isinstance(n, (ast.Import, ast.ImportFrom))
        and not (isinstance(n, ast.ImportFrom) and n.module == "__future__")
    ]
    first = imports[0]
    assert isinstance(first, ast.Import) and first.names[0].name == "_common", (
        f"{script.name}: the first import must be `import _common` (it pins the CPU kernels before numpy/torch load)"
    )
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "add_argument" and node.args:
            flag = getattr(node.args[0], "value", "")
            if isinstance(flag, str) and flag.startswith("--") and flag not in NOT_PATHS:
                assert not any(k.arg == "default" for k in node.keywords), (
                    f"{script.name}: {flag} has a default path; paths come from dvc.yaml's cmd only"
                )
    assert not any(
        isinstance(n, ast.ImportFrom)
        and module_file(n.module or "") in {p for p in STAGES.glob("*.py") if not p.name.startswith("_")}
        for n in ast.walk(tree)
    ), f"{script.name}: imports another stage script; shared code goes in a stages/_*.py helper"


def test_every_dvc_file_is_checked():
    assert {p.relative_to(ROOT).as_posix() for p in DVC_FILES} == set(contract.DVC_FILES)


# --- the kernel pins -------------------------------------------------------------------------------

PIN_REPORT = """
import sys; sys.path.insert(0, "stages"); sys.argv = ["stages/truth.py"]
import _common, json, os, numpy, threadpoolctl, torch, scipy.linalg
from numpy._core._multiarray_umath import __cpu_features__ as npy
print(json.dumps({"env": {k: os.environ.get(k) for k in _common.KERNEL_PINS},
                  "torch_capability": torch.backends.cpu.get_cpu_capability(), "torch_threads": torch.get_num_threads(),
                  "openblas": sorted({i.get("architecture") for i in threadpoolctl.threadpool_info()
                                      if i.get("internal_api") == "openblas"}),
                  "numpy_avx512": bool(npy.get("X86_V4")), "has_avx2": bool(npy.get("AVX2"))}))
torch.ones(8, 8) @ torch.ones(8, 8)  # one SGEMM after the report, for MKL_VERBOSE's line of the branch it took
"""


@pytest.mark.slow  # trains to convergence or starts a process: the full tier only
def test_kernel_pins_are_in_force_in_a_stage_process():
    env = {k: v for k, v in os.environ.items() if k not in _common.KERNEL_PINS}
    env["ATEN_CPU_CAPABILITY"] = "avx512"  # a user's setting is overridden by the pin
    env["MKL_VERBOSE"] = "1"  # MKL prints each call with its CNR branch
    proc = subprocess.run(
        [sys.executable, "-c", PIN_REPORT], cwd=ROOT, env=env, capture_output=True, text=True, check=True
    )
    lines = proc.stdout.strip().splitlines()
    got = json.loads(next(line for line in lines if line.startswith("{")))
    # the bits of torch's SGEMMs are MKL's COMPATIBLE branch on Intel and AMD alike (an AVX2 pin runs AUTO on AMD)
    sgemm = [line for line in lines if "SGEMM(" in line]
    assert sgemm and all("CNR:COMPATIBLE" in line for line in sgemm), sgemm or lines[:5]
    assert got["env"] == _common.KERNEL_PINS
    assert got["torch_threads"] == 1
    assert got["numpy_avx512"] is False
    if got["has_avx2"]:
        assert got["torch_capability"] == "AVX2"
        assert got["openblas"] == ["Haswell"]


if __name__ == "__main__":
    for file, name, entry in CASES:
        print(f"{file.relative_to(ROOT)}:{name}")
        for path in sorted(required_deps(script_of(file, entry))):
            print(f"      - {path.relative_to(wdir_of(file, entry)) if wdir_of(file, entry) in path.parents else path}")


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_code_deps_are_package_folders_inside_the_project(case):
    """Every project names the library's packages as folders, a sub-project through its ``src`` link (a symlink to
    ../src), so that its .dvcignore keeps __pycache__ out of their hashes: no dep reaches ../src directly, and no
    module of a package is listed alone."""
    file, name, entry = case
    project = file.parent
    link = src_link(project)
    raw = [d if isinstance(d, str) else next(iter(d)) for d in entry.get("deps") or []]
    outside = [d for d in raw if os.path.normpath(os.path.join(project, d)).startswith(str(ROOT / "src"))]
    if project != ROOT:
        assert not outside, f"{file.relative_to(ROOT)}: stage '{name}' names ../src directly: {outside}"
    prefix = os.path.relpath(link, project)
    modules = [d for d in raw if d.startswith(f"{prefix}/uvfa/") and d.count("/") > prefix.count("/") + 2]
    assert not modules, f"{file.relative_to(ROOT)}: stage '{name}' lists package modules, not their folder: {modules}"


@pytest.mark.parametrize(
    "project", sorted({f.parent for f in DVC_FILES}), ids=lambda p: p.relative_to(ROOT).as_posix() or "."
)
def test_each_project_ignores_bytecode_in_its_package_folders(project, tmp_path):
    """The .dvcignore that makes a package-folder dep blind to the bytecode Python writes beside its modules."""
    text = (project / ".dvcignore").read_text()
    assert "__pycache__/" in text.split() and "*.pyc" in text.split()
    assert src_link(project).resolve() == ROOT / "src"


def test_a_subproject_without_its_src_link_is_refused(tmp_path):
    (tmp_path / "src").mkdir()  # a folder, not the link
    with pytest.raises(ConfigError, match="must be a symlink to ../src"):
        src_link(tmp_path)


@pytest.mark.parametrize("dvc_file", DVC_FILES, ids=[str(p.relative_to(ROOT)) for p in DVC_FILES])
def test_every_lock_entry_is_a_stage_of_its_dvc_yaml(dvc_file, monkeypatch):
    """DVC keeps the lock entry of a matrix cell whose value left its sweep list (neither `dvc repro` nor
    `uvfa ray-repro` prunes it): a stale entry, whose outs are gone, that no `dvc status` reports."""
    from dvc.repo import Repo

    monkeypatch.chdir(dvc_file.parent)
    with Repo(str(dvc_file.parent)) as repo:
        names = {s.addressing for s in repo.index.stages}
    lock = yaml.load((dvc_file.parent / "dvc.lock").read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    stale = sorted(set(lock["stages"]) - names)
    assert not stale, f"{dvc_file.relative_to(ROOT)}: lock entries of stages it no longer has: {stale}"


# --- top-level plots -------------------------------------------------------------------------------


def plot_paths(entry) -> list[str]:
    """The files of one top-level ``plots:`` entry: an image path, or an id whose y (and x) name files."""
    if isinstance(entry, str):
        return [entry]
    ((plot_id, props),) = entry.items()
    files = [f for axis in ("x", "y") if isinstance((props or {}).get(axis), dict) for f in props[axis]]
    return files or [plot_id]


@pytest.mark.parametrize("dvc_file", DVC_FILES, ids=[str(p.relative_to(ROOT)) for p in DVC_FILES])
def test_top_level_plots_lie_inside_their_project_and_exist(dvc_file):
    """DVC reads a top-level plot through the filesystem of the project whose dvc.yaml declares it, which cannot reach
    outside that project: ``../reports/...`` in experiments/ or pacman/ fails in ``dvc plots show`` (a
    FileNotFoundError per plot). Their plots are declared in the root dvc.yaml instead, with ids unique there."""
    entries = yaml.safe_load(dvc_file.read_text()).get("plots") or []
    project = dvc_file.parent
    ids = [e if isinstance(e, str) else next(iter(e)) for e in entries]
    assert len(ids) == len(set(ids)), f"{dvc_file.relative_to(ROOT)}: plot ids repeat"
    for entry in entries:
        for rel in plot_paths(entry):
            path = (project / rel).resolve()
            assert project in path.parents, f"{dvc_file.relative_to(ROOT)}: plot {rel} lies outside {project.name}/"
            assert path.is_file(), f"{dvc_file.relative_to(ROOT)}: plot {rel} does not exist"
