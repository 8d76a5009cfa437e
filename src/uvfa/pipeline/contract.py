"""The pipeline contract: what a stage of a ``dvc.yaml`` declares, what its script imports, and the check of both.

"Change a param, rerun only what changed" holds when every stage lists exactly the params it reads and declares
every file it opens. Two checks hold it, both from here:

* inside every stage that ``dvc repro`` runs: :func:`check_contract`, called by the run wrapper of
  ``stages/_common.py`` after the stage succeeded, compares the params it read (:data:`uvfa.pipeline.params.LOADED`)
  and the files it opened (the audit hook's record) with its ``dvc.yaml`` entry; a mismatch fails the stage, so DVC
  records no lock entry for it;
* statically, in tests/test_dvc_contract.py and scripts/sync_deps.py: :func:`required_deps`, the transitive
  closure of the project modules a stage script imports (imports inside functions included) and the data files
  those modules read (:data:`DATA`), which the stage's deps must cover.
"""

from __future__ import annotations

import ast
import functools
import os
import re
import shlex
import sys
from pathlib import Path
from typing import Any, Iterable, Mapping

import yaml

from uvfa.core.errors import ConfigError
from uvfa.pipeline.params import LOADED

__all__ = [
    "DATA",
    "DVC_FILES",
    "ROOT",
    "check_contract",
    "command",
    "covered",
    "declared_params",
    "declared_paths",
    "first_item",
    "import_closure",
    "imports_of",
    "module_file",
    "repo_root",
    "required_deps",
    "resolve_item",
    "script_of",
    "src_link",
    "stage_entry",
    "wdir_of",
]

#: The pipelines, relative to the repository: experiments/ and pacman/ are DVC projects of their own
#: (dvc init --subdir), so that the root's `dvc repro` and `dvc status` neither parse nor list their stages.
DVC_FILES = ("dvc.yaml", "experiments/dvc.yaml", "pacman/dvc.yaml")
#: The repository of this checkout (src/uvfa/pipeline/ lies three folders down), whose stage scripts and modules
#: the import closures are made of.
ROOT = Path(__file__).resolve().parents[3]
_SRC = ROOT / "src"
_STAGES = ROOT / "stages"
#: Files that project modules read at run time (found by __file__ / importlib.resources in the module), relative to
#: the repository. This module finds the repository from its own path only to compute import closures, which no
#: stage does; it reads no file beside itself.
DATA: dict[str, list[str]] = {
    "src/uvfa/envs/lavaworld.py": ["src/uvfa/envs/lava_layouts"],
    "src/uvfa/pipeline/contract.py": [],
}
_YAML_LOADER = getattr(
    yaml, "CSafeLoader", yaml.SafeLoader
)  # libyaml where present: the contract check reads three files


# --- the import closure, from the AST --------------------------------------------------------------


def module_file(name: str) -> Path | None:
    """The project file of module ``name``: src/uvfa/... or a helper beside the stage scripts."""
    parts = name.split(".")
    if parts[0] == "uvfa":
        base = _SRC.joinpath(*parts)
        for path in (base.with_suffix(".py"), base / "__init__.py"):
            if path.is_file():
                return path
        return None
    if len(parts) == 1 and (_STAGES / f"{name}.py").is_file():
        return _STAGES / f"{name}.py"
    return None


@functools.lru_cache(maxsize=None)
def imports_of(path: Path) -> frozenset[Path]:
    """Project files that ``path`` imports anywhere (module level and inside functions), with their packages."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        for name in names:
            parts = name.split(".")
            for i in range(1, len(parts) + 1):  # importing uvfa.x runs uvfa/__init__.py first
                target = module_file(".".join(parts[:i]))
                if target is not None:
                    found.add(target)
    return frozenset(found)


def import_closure(script: Path) -> set[Path]:
    """``script`` and every project file it imports, transitively."""
    seen, todo = set(), [script]
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        todo.extend(imports_of(path) - seen)
    return seen


def required_deps(script: Path) -> set[Path]:
    """What a stage running ``script`` must declare as deps: its import closure and the data files it reads."""
    closure = import_closure(script)
    data = {ROOT / d for f in closure for d in DATA.get(f.relative_to(ROOT).as_posix(), [])}
    return closure | data


# --- a stage's definition in its dvc.yaml ----------------------------------------------------------


def wdir_of(file: Path, entry: dict) -> Path:
    """The folder a stage of ``file`` runs in."""
    return (file.parent / entry.get("wdir", ".")).resolve()


def first_item(file: Path, entry: dict) -> dict:
    """The first value of each key of a matrix stage's sweep (the vars come from the params.yaml beside the
    dvc.yaml)."""
    if "matrix" not in entry:
        return {}
    params = yaml.safe_load((file.parent / "params.yaml").read_text())
    item = {}
    for key, ref in entry["matrix"].items():
        section, field = ref.strip("${}").split(".")
        item[key] = params[section][field][0]
    return item


def command(file: Path, entry: dict) -> list[str]:
    """The stage's cmd as argv, the first matrix value substituted."""
    argv = shlex.split(resolve_item(entry["cmd"], first_item(file, entry)))
    assert argv[0] == "python" and argv[1].endswith(".py"), f"cmd must be `python <script> ...`, got {entry['cmd']!r}"
    return argv[1:]


def script_of(file: Path, entry: dict) -> Path:
    """The script a stage of ``file`` runs."""
    return (wdir_of(file, entry) / command(file, entry)[0]).resolve()


def src_link(project: Path) -> Path:
    """The folder through which the DVC project at ``project`` names the library in its deps: the repository's
    ``src`` for the root project, the project's own ``src`` link (a committed symlink to ``../src``) for a
    sub-project, so that the project's .dvcignore (``__pycache__/``) applies to its package-folder deps (DVC applies
    a .dvcignore only inside its project). A ConfigError if a sub-project lacks the link."""
    project = Path(project).resolve()
    if project == ROOT:
        return _SRC
    link = project / "src"
    if not (link.is_symlink() and link.resolve() == _SRC):
        raise ConfigError(f"{os.path.relpath(link, ROOT)}: must be a symlink to ../src (ln -s ../src {link.name})")
    return link


def repo_root(start: Path) -> Path:
    """The git repository holding ``start`` (DVC_ROOT is a sub-project's folder for experiments/)."""
    start = start.resolve()
    for folder in (start, *start.parents):
        if (folder / ".git").exists():
            return folder
    return start


def stage_entry(root: Path, addressing: str, script: str) -> tuple[Path, str, dict, dict]:
    """(dvc.yaml path, stage name, its raw definition, matrix item) of the stage DVC names ``addressing``.

    DVC names a stage ``name``, ``file:name`` or ``file:name@value`` (a matrix cell) relative to where
    ``dvc repro`` was started; the file is matched by its ending and, if still ambiguous, by the script,
    then by the project DVC runs (``DVC_ROOT``: a stage name and script both pipelines use, e.g. factorise).
    """
    file_part, _, name = addressing.rpartition(":")
    base, _, value = name.partition("@")
    found = []
    for rel in DVC_FILES:
        path = root / rel
        if not path.is_file() or (file_part and not rel.endswith(os.path.normpath(file_part).lstrip("./"))):
            continue
        stages = (yaml.load(path.read_text(), Loader=_YAML_LOADER) or {}).get("stages") or {}
        if base in stages and script in str(stages[base].get("cmd", "")):
            found.append((path, base, stages[base]))
    if len(found) > 1 and os.environ.get("DVC_ROOT"):  # one script, one stage name, two projects: the running one
        found = [f for f in found if f[0].parent == Path(os.environ["DVC_ROOT"]).resolve()]
    if len(found) != 1:
        raise ConfigError(f"dvc.yaml contract: {len(found)} stages match DVC_STAGE={addressing!r} running {script}")
    path, base, entry = found[0]
    item = {}
    if "matrix" in entry:
        keys = list(entry["matrix"])
        # DVC joins a cell's values with "-" in the matrix's order; only the first key's values may hold a "-"
        parts = [value] if len(keys) == 1 else value.rsplit("-", len(keys) - 1)
        if len(parts) != len(keys):
            raise ConfigError(f"dvc.yaml contract: {addressing!r} does not name one value of each of {keys}")
        item.update(zip(keys, parts))
    return path, base, entry, item


def resolve_item(text: str, item: dict, params: Mapping[str, Any] | None = None) -> str:
    """``text`` with DVC's ``${item.key}`` (a matrix value) and ``${section.key}`` (a value of ``params``, the
    params.yaml beside the dvc.yaml: DVC's default vars) interpolated."""

    def value(m: re.Match) -> str:
        head, key = m.group(1), m.group(2)
        if head == "item":
            return str(item[key])
        if params is None or key not in (params.get(head) or {}):
            raise ConfigError(f"dvc.yaml contract: ${{{head}.{key}}} is not a value of params.yaml")
        return str(params[head][key])

    return re.sub(r"\$\{(\w+)\.(\w+)\}", value, text)


def declared_params(entry: dict, dvc_file: Path, root: Path) -> dict[str, set[str]]:
    """params file (relative to the repo) -> ``section.key`` names the stage lists; a section stands for its keys."""
    wdir = (dvc_file.parent / entry.get("wdir", ".")).resolve()
    default = os.path.relpath(wdir / "params.yaml", root)
    out: dict[str, set[str]] = {}
    for item in entry.get("params") or []:
        groups = item.items() if isinstance(item, dict) else [(default, [item])]
        for file, keys in groups:
            rel = os.path.relpath((wdir / file).resolve(), root) if file != default else default
            raw = yaml.load((root / rel).read_text(), Loader=_YAML_LOADER) or {}
            for key in keys or []:
                section, _, field = key.partition(".")
                if field:
                    out.setdefault(rel, set()).add(key)
                else:
                    out.setdefault(rel, set()).update(f"{section}.{k}" for k in (raw.get(section) or {}))
    return out


def declared_paths(entry: dict, dvc_file: Path, root: Path, item: dict) -> tuple[set[Path], set[Path]]:
    """Absolute deps and outs (outs, metrics, plots) of a stage definition, matrix items and params values (a
    layout file's dep: ``${env.layout_file}``) resolved."""
    wdir = (dvc_file.parent / entry.get("wdir", ".")).resolve()
    vars_file = dvc_file.parent / "params.yaml"
    params = (yaml.load(vars_file.read_text(), Loader=_YAML_LOADER) or {}) if vars_file.is_file() else {}

    def paths(keys):
        found = set()
        for key in keys:
            for x in entry.get(key) or []:
                found.add((wdir / resolve_item(x if isinstance(x, str) else next(iter(x)), item, params)).resolve())
        return found

    return paths(["deps"]), paths(["outs", "metrics", "plots"])


def covered(path: Path, declared: set[Path]) -> bool:
    """Whether ``path`` is one of ``declared`` or lies in a declared folder."""
    return any(path == d or d in path.parents for d in declared)


# --- the check inside a stage ----------------------------------------------------------------------


def _bytecode(path: Path) -> bool:
    """A module's bytecode cache: __pycache__/<name>.<tag>.pyc, or the temp file <...>.pyc.<id> Python writes it
    through (importlib's atomic write) the first time a module is imported from a fresh checkout."""
    return path.parent.name == "__pycache__" and re.fullmatch(r"[^.]+\..+\.pyc(\.\d+)?", path.name) is not None


def _source_of(path: Path) -> Path:
    """The file an opened path stands for: a module's .py for its __pycache__ .pyc, a target for its temp file."""
    if _bytecode(path):
        return path.parent.parent / (path.name.split(".")[0] + ".py")
    m = re.fullmatch(r"\.(.+)\.[^.]+\.tmp", path.name)  # uvfa.data.io.atomic_path's temp file beside the target
    return path.with_name(m.group(1)) if m else path


def check_contract(addressing: str, opened: Iterable[tuple[str, bool]]) -> None:
    """A ConfigError unless this process read exactly the params and opened only the paths its stage declares.

    addressing: the stage as DVC names it (``DVC_STAGE``). opened: (path, written) of every file the stage opened,
    as the audit hook of ``stages/_common.py`` recorded them (taken before this check opens dvc.yaml and the
    params.yaml DVC's vars are in).
    """
    opened = list(opened)
    root = repo_root(Path(os.environ.get("DVC_ROOT") or os.getcwd()))
    script = os.path.relpath(Path(sys.argv[0]).resolve(), root)
    dvc_file, name, entry, item = stage_entry(root, addressing, script)
    where = f"{os.path.relpath(dvc_file, root)}: stage '{name}'"
    listed = declared_params(entry, dvc_file, root)
    read: dict[str, set[str]] = {}
    for params in LOADED:
        read.setdefault(os.path.relpath(Path(params.path).resolve(), root), set()).update(params.read)
    for file in sorted(set(listed) | set(read)):
        missing, extra = (
            read.get(file, set()) - listed.get(file, set()),
            listed.get(file, set()) - read.get(file, set()),
        )
        if missing:
            raise ConfigError(f"{where} reads {', '.join(sorted(missing))} of {file}, which its params do not list")
        if extra:
            raise ConfigError(f"{where} lists params {', '.join(sorted(extra))} of {file}, which it does not read")
    deps, outs = declared_paths(entry, dvc_file, root, item)
    skip = {root / ".venv", root / ".git", root / ".dvc", *(root / f for f in DVC_FILES)}
    skip |= {Path(p.path).resolve() for p in LOADED}
    for raw, written in opened:
        # writing a module's bytecode is Python caching an import: it stands for reading the module
        written = written and not _bytecode(Path(os.path.abspath(raw)))
        path = _source_of(Path(os.path.abspath(raw)))
        if root not in path.parents or covered(path, skip) or path == Path(sys.argv[0]).resolve():
            continue
        if written and not covered(path, outs):
            raise ConfigError(f"{where} wrote {os.path.relpath(path, root)}, which is not one of its outs")
        if not written and not covered(path, deps | outs):
            raise ConfigError(f"{where} opened {os.path.relpath(path, root)}, which is not one of its deps")
