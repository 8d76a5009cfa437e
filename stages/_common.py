"""Shared plumbing of the stage scripts: kernel pins, params, one-line errors, environment tables.

Every stage script imports this module first (tests/test_dvc_contract.py checks it), so that

* the CPU kernel pins (:data:`KERNEL_PINS`) are in the environment before numpy, scipy or torch load:
  the artefacts then do not depend on which CPU of this kind runs the stage;
* params are read only through :func:`load_params` and :meth:`Params.config`, which refuse unknown
  sections and keys (naming the nearest valid one) and record what the stage read;
* under ``dvc repro`` (``DVC_STAGE`` set) :func:`run` checks, after the stage succeeded, that the
  params it read are exactly the ones its ``dvc.yaml`` entry lists and that every repository file
  it opened (modules it imported, inputs, outputs) is a declared dep or out; a mismatch fails the
  stage, so DVC records no lock entry for it.

Only the stages read params files; the library gets typed configs.
"""

from __future__ import annotations

import os
import sys

#: Environment pins of the CPU kernel paths, set before numpy, scipy or torch load. Without them torch
#: (its own vectorised kernels, MKL's BLAS/LAPACK, oneDNN) and OpenBLAS (numpy, scipy) pick AVX-512
#: code where the CPU has it and AVX2 code where not, and results differ in the last bits, which
#: training amplifies. AVX2 is on every x86-64 CPU of the machines this project runs on.
KERNEL_PINS: dict[str, str] = {
    "ATEN_CPU_CAPABILITY": "avx2",  # torch's vectorised ATen kernels
    # MKL's conditional numerical reproducibility (CNR): its COMPATIBLE branch gives the same bits on Intel and
    # AMD CPUs alike. "AVX2" holds only on Intel: on AMD, MKL ignores it and runs CNR:AUTO (MKL_VERBOSE=1 shows the
    # branch), so torch's SGEMMs round otherwise there and bootstrapping drifts (0.448 vs 0.551 after 10^4 updates)
    "MKL_CBWR": "COMPATIBLE",
    "ONEDNN_MAX_CPU_ISA": "AVX2",  # oneDNN (torch.backends.mkldnn)
    "DNNL_MAX_CPU_ISA": "AVX2",  # the same, by its older name
    "OPENBLAS_CORETYPE": "Haswell",  # the AVX2 kernels of the OpenBLAS that numpy and scipy ship
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",  # numpy's AVX-512 ufunc loops
    # one thread everywhere: reductions split over threads sum in another order (MKL CNR needs it too)
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
}
os.environ.update(KERNEL_PINS)
# numba's on-disk cache of compiled kernels (uvfa.learn.horde, cache=True) outside the repository: a stage writes
# only its outs (check_contract), and a compiled kernel is a cache of this machine, not an artefact
os.environ.setdefault(
    "NUMBA_CACHE_DIR", os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "uvfa", "numba")
)
# ... filed by module name, not by checkout path, so a clone or temp copy of the project reuses them
# (uvfa.core.jit_cache; numba's own locators after it for other code)
os.environ.setdefault(
    "NUMBA_CACHE_LOCATOR_CLASSES",
    "uvfa.core.jit_cache.PackageCacheLocator,UserProvidedCacheLocator,InTreeCacheLocator,UserWideCacheLocator",
)

_AUDITED: list[tuple[str, bool]] = []  # (path, written) of every file opened, when under dvc repro


def _audit(event: str, args: tuple) -> None:
    if event == "open" and args and isinstance(args[0], (str, bytes, os.PathLike)):
        mode = args[1] if len(args) > 1 else "r"
        flags = args[2] if len(args) > 2 else 0
        written = (isinstance(mode, str) and any(c in mode for c in "wax+")) or (
            isinstance(flags, int) and bool(flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT))
        )
        _AUDITED.append((os.fsdecode(args[0]), written))


if os.environ.get("DVC_STAGE"):
    sys.addaudithook(_audit)

import argparse  # noqa: E402  (after the pins, on purpose)
import dataclasses  # noqa: E402
import difflib  # noqa: E402
import json  # noqa: E402
import re  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any, Callable, Mapping  # noqa: E402

import numpy as np  # noqa: E402
import yaml  # noqa: E402

from uvfa.core.config import GYM_KEYS, SECTIONS, EnvConfig, from_mapping  # noqa: E402
from uvfa.core.errors import ConfigError, InputError, UvfaError  # noqa: E402
from uvfa.core.mdp import TabularMDP  # noqa: E402
from uvfa.data.io import check_input_file, read_parquet, read_parquet_metadata  # noqa: E402
from uvfa.envs.gridworld import Layout, parse_layout  # noqa: E402
from uvfa.envs.world import (  # noqa: E402
    LAYOUT_FILE_NAMES,
    World,
    check_world_name,
    load_world,
    world_from_text,
)

LAYOUTS_DIR = "layouts"
_YAML_LOADER = getattr(
    yaml, "CSafeLoader", yaml.SafeLoader
)  # libyaml where present: the contract check reads three files


def parser(description: str, params: str = "params.yaml") -> argparse.ArgumentParser:
    """A stage's argument parser with ``--params`` (default ``params``); paths come from dvc.yaml's cmd."""
    p = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--params", default=params, help=f"params file (default: {params})")
    return p


def nearest(name: str, allowed) -> str:
    """`` (did you mean 'x'?)`` for the closest allowed name, or an empty string."""
    close = difflib.get_close_matches(str(name), [str(a) for a in allowed], n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


class Params:
    """A params file checked against its sections, recording each ``section.key`` a stage reads.

    path: the file. schema: section name -> config dataclass. raw: the parsed YAML mapping.
    A section or key absent from the file takes the dataclass default (and is still recorded as read).
    """

    def __init__(self, path: str | Path, schema: Mapping[str, type], raw: Mapping[str, Any]):
        self.path = str(path)
        self.schema = dict(schema)
        self.raw = dict(raw)
        self.read: set[str] = set()
        for section, values in self.raw.items():
            if section not in self.schema:
                raise ConfigError(
                    f"{self.path}: unknown section '{section}'{nearest(section, self.schema)}; "
                    f"the sections are {', '.join(self.schema)}"
                )
            if values is None:
                continue
            if not isinstance(values, Mapping):
                raise ConfigError(f"{section}: expected a mapping of keys to values, got {type(values).__name__}")
            fields = [f.name for f in dataclasses.fields(self.schema[section])]
            for key in values:
                if key not in fields:
                    raise ConfigError(
                        f"{section}.{key}: unknown key{nearest(key, fields)}; "
                        f"allowed keys of '{section}' are {', '.join(fields)}"
                    )
        LOADED.append(self)

    def config(self, section: str, exclude: tuple[str, ...] = ()):
        """The validated typed config of ``section``; records every field but ``exclude`` as read.

        exclude: fields the stage's output does not depend on (a sweep list, which only decides which
        cells exist), still validated.
        """
        if section not in self.schema:
            raise ConfigError(
                f"{section}: unknown section{nearest(section, self.schema)}; "
                f"the sections of {self.path} are {', '.join(self.schema)}"
            )
        cls = self.schema[section]
        self.read.update(f"{section}.{f.name}" for f in dataclasses.fields(cls) if f.name not in exclude)
        return from_mapping(cls, section, self.raw.get(section))

    def sweep(self, section: str, key: str) -> list:
        """The values of the sweep list ``section.key`` (a report collects the cells of exactly these)."""
        cfg = self.config(
            section, exclude=tuple(f.name for f in dataclasses.fields(self.schema[section]) if f.name != key)
        )
        return list(getattr(cfg, key))


LOADED: list[Params] = []


def load_params(path: str | Path, schema: Mapping[str, type] | None = None) -> Params:
    """The params file at ``path`` checked against ``schema`` (default: the root pipeline's sections)."""
    schema = SECTIONS if schema is None else schema
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: params file not found") from None
    except (yaml.YAMLError, ValueError) as exc:  # ValueError: an integer past Python's 4,300-digit limit
        raise ConfigError(f"{path}: not valid YAML ({exc})".replace("\n", " ")) from None
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: must be a mapping of sections")
    return Params(path, schema, raw)


class ParamsProbed(Exception):
    """Raised by :func:`params_done` in a params probe (``UVFA_PARAMS_PROBE`` set): the stage stops there."""


def params_done() -> None:
    """Mark the end of a stage's param reads: every stage reads all its params, then calls this, then works.

    With ``UVFA_PARAMS_PROBE`` set (tests/test_dvc_contract.py), the stage stops here and :func:`run`
    reports what it read, so the contract test learns each stage's params without running its work.
    """
    if os.environ.get("UVFA_PARAMS_PROBE"):
        raise ParamsProbed()


def params_read() -> dict[str, list[str]]:
    """params file -> the sorted ``section.key`` names this process read (a file checked whole but none of whose
    params were read, stages/check_params.py's, is left out: its stage lists no params)."""
    read: dict[str, set[str]] = {}
    for params in LOADED:
        read.setdefault(params.path, set()).update(params.read)
    return {path: sorted(keys) for path, keys in read.items() if keys}


def as_dict(cfg) -> dict:
    return dataclasses.asdict(cfg)


def env_settings(cfg: EnvConfig) -> dict:
    """The env params as the artefacts' provenance records them: a gym world's keys (GYM_KEYS) only for a gym
    world, which alone reads them (so the other worlds' artefacts do not change with them)."""
    settings = as_dict(cfg)
    if cfg.name != "gym":  # a named gym world's keys are its name's (uvfa.envs.world.GYM_WORLDS)
        settings = {k: v for k, v in settings.items() if k not in GYM_KEYS}
    return settings


def env_world(cfg: EnvConfig) -> World:
    """The world the env params select; a layout file must lie under layouts/ (a declared DVC dep)."""
    check_world_name(cfg.name)
    if cfg.name in LAYOUT_FILE_NAMES and cfg.layout_file:
        path = Path(cfg.layout_file)
        inside = Path(os.path.normpath(path)).parts[:1] == (LAYOUTS_DIR,)
        if path.is_absolute() or not inside:
            raise ConfigError(
                f"env.layout_file: must be a path under {LAYOUTS_DIR}/ (which dvc.yaml tracks), got {cfg.layout_file!r}"
            )
    return load_world(cfg)


def world_metadata(world: World, gamma: float) -> dict:
    """What read_world needs to rebuild the world, for the env stage's table metadata."""
    extra = {}
    if world.kind == "gym":
        from uvfa.envs.gym_world import world_metadata as gym_metadata

        extra = gym_metadata(world)
    return {
        **extra,
        "kind": world.kind,
        "layout": world.text,
        "gamma": gamma,
        "height": world.height,
        "width": world.width,
        "n_rooms": world.n_rooms,
        "n_actions": world.n_actions,
        "channels": ",".join(world.channels),
    }


def read_dynamics(dynamics_path: str, n_s: int, n_a: int, states_path: str) -> np.ndarray:
    """(S, A) next_state of the env stage's dynamics table, checked to hold every (state, action) once."""
    dyn = read_parquet(dynamics_path, ["state", "action", "next_state"])
    if len(dyn) != n_s * n_a:
        raise InputError(f"{dynamics_path}: {len(dyn)} rows, expected {n_s} states x {n_a} actions")
    check_indices(dyn["state"].to_numpy(), n_s, "states", dynamics_path, states_path)
    check_indices(dyn["action"].to_numpy(), n_a, "actions", dynamics_path, states_path)
    check_indices(dyn["next_state"].to_numpy(), n_s, "states", dynamics_path, states_path)
    next_state = np.full((n_s, n_a), -1, dtype=np.int64)
    next_state[dyn["state"].to_numpy(), dyn["action"].to_numpy()] = dyn["next_state"].to_numpy()
    if (next_state < 0).any():
        raise InputError(f"{dynamics_path}: has missing or repeated (state, action) rows")
    return next_state


def _read_gym_world(states_path: str, dynamics_path: str | None, meta: dict) -> World:
    from uvfa.envs.gym_world import world_from_tables

    if dynamics_path is None:
        raise InputError(f"{states_path}: a gym world is rebuilt from its tables and needs the dynamics table too")
    columns = read_parquet_metadata(states_path).get("columns", {})
    wanted = ["state", "room", "row", "col", "goal", "gamma_ext"] + (["dir"] if "dir" in columns else [])
    states = read_parquet(states_path, wanted)
    if not np.array_equal(states["state"].to_numpy(), np.arange(len(states))):
        raise InputError(f"{states_path}: states must be numbered 0 .. S-1 in order")
    try:
        n_a = int(meta["n_actions"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{states_path}: metadata lacks n_actions (rerun the env stage)") from None
    next_state = read_dynamics(dynamics_path, len(states), n_a, states_path)
    return world_from_tables(meta, states, next_state, states_path)


def read_world(states_path: str, dynamics_path: str | None = None) -> World:
    """The world of the env stage's tables, rebuilt from the states table's metadata and checked against the tables
    (a gym world from the tables themselves: it needs ``dynamics_path``)."""
    check_input_file(states_path)
    meta = read_parquet_metadata(states_path)
    if isinstance(meta, dict) and meta.get("kind") == "gym":
        return _read_gym_world(states_path, dynamics_path, meta)
    states = read_parquet(states_path, ["state", "room", "row", "col", "gamma_ext"])
    try:
        kind, text, gamma = meta["kind"], meta["layout"], float(meta["gamma"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{states_path}: metadata lacks kind, layout or gamma (rerun the env stage)") from None
    try:
        world = world_from_text(kind, text, gamma, source=str(states_path))
    except ConfigError as exc:
        raise InputError(f"{states_path}: the layout in its metadata does not parse ({exc})") from None
    if not np.array_equal(states["state"].to_numpy(), np.arange(len(states))):
        raise InputError(f"{states_path}: states must be numbered 0 .. S-1 in order")
    if not np.array_equal(states[["room", "row", "col"]].to_numpy(), world.cells):
        raise InputError(f"{states_path}: state cells do not match the layout in its metadata")
    if not np.allclose(states["gamma_ext"].to_numpy(np.float64), world.mdp.gamma_ext):
        raise InputError(f"{states_path}: gamma_ext does not match the layout and gamma in its metadata")
    if dynamics_path is not None:
        next_state = read_dynamics(dynamics_path, world.n_states, world.n_actions, states_path)
        if not np.array_equal(next_state, world.mdp.next_state):
            raise InputError(f"{dynamics_path}: transitions do not match the layout in {states_path}")
    return world


def read_env(states_path: str, dynamics_path: str) -> tuple[Layout, TabularMDP]:
    """Gridworld layout and tabular model from the env stage's tables (the four-rooms experiments)."""
    world = read_world(states_path, dynamics_path)
    if world.kind != "gridworld":
        raise InputError(
            f"{states_path}: this needs a gridworld (env.name four_rooms or file), but the tables hold a {world.kind}"
        )
    return parse_layout(world.text, source=str(states_path)), world.mdp


def check_indices(values: np.ndarray, bound: int, what: str, path: str, other: str) -> None:
    """An InputError unless every value lies in [0, bound)."""
    if len(values) and (values.min() < 0 or values.max() >= bound):
        raise InputError(f"{path}: has {what} outside the {bound} that {other} describes")


def check_goals(goals: np.ndarray, n_goals: int, path: str, states_path: str) -> None:
    """An InputError unless ``goals`` are distinct goals of the world (a goal table's goal column; states where
    goals are states)."""
    if len(goals) == 0:
        raise InputError(f"{path}: lists no goals")
    check_indices(goals, n_goals, "goals", path, states_path)
    if len(np.unique(goals)) != len(goals):
        raise InputError(f"{path}: lists a goal more than once")


def read_table_q(path: str, goals: np.ndarray, n_states: int, n_actions: int) -> np.ndarray:
    """A long (goal, state, action, value) table as (G, S, A) for the given goals."""
    return _table_q(read_parquet(path, ["goal", "state", "action", "value"]), path, goals, n_states, n_actions)


def read_goal_table_q(path: str, n_states: int, n_actions: int) -> tuple[np.ndarray, np.ndarray]:
    """(goals, Q) of a long (goal, state, action, value) table for every goal it holds: the sorted distinct goals
    (G,) and (G, S, A), the file read once."""
    frame = read_parquet(path, ["goal", "state", "action", "value"])
    goals = np.unique(frame["goal"].to_numpy())
    return goals, _table_q(frame, path, goals, n_states, n_actions)


def _table_q(frame, path: str, goals: np.ndarray, n_states: int, n_actions: int) -> np.ndarray:
    goal_pos = {int(g): i for i, g in enumerate(goals)}
    frame = frame[frame["goal"].isin(goal_pos)]
    if len(frame) != len(goals) * n_states * n_actions:
        raise InputError(f"{path}: does not hold every (state, action) for the {len(goals)} goals asked for")
    q = np.full((len(goals), n_states, n_actions), np.nan)
    gi = frame["goal"].map(goal_pos).to_numpy()
    q[gi, frame["state"].to_numpy(), frame["action"].to_numpy()] = frame["value"].to_numpy()
    if np.isnan(q).any():
        raise InputError(f"{path}: has missing or repeated (goal, state, action) rows")
    return q


# --- the pipeline contract, checked inside every stage that dvc repro runs -----------------------

#: The pipelines, relative to the repository: experiments/ and pacman/ are DVC projects of their own
#: (dvc init --subdir), so that the root's `dvc repro` and `dvc status` neither parse nor list their stages.
DVC_FILES = ("dvc.yaml", "experiments/dvc.yaml", "pacman/dvc.yaml")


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
        (key,) = entry["matrix"]  # the project's sweeps have one key
        item[key] = value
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
    return any(path == d or d in path.parents for d in declared)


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


def check_contract(addressing: str) -> None:
    """A ConfigError unless this process read exactly the params and opened only the paths its stage declares."""
    opened = list(_AUDITED)  # the stage's own opens, not this check's (dvc.yaml, the params.yaml DVC's vars are in)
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


def run(main: Callable[[], None]) -> None:
    """Run a stage's main; a UvfaError becomes one line on stderr and exit status 2.

    BLAS runs on one thread: LAPACK's results (the SVD, linear solves) differ in the last bits with
    the thread count, and the artefacts must not depend on the machine. Under ``dvc repro`` the stage
    then checks its own contract (:func:`check_contract`).
    """
    from threadpoolctl import threadpool_limits

    try:
        with threadpool_limits(limits=1):
            try:
                main()
            except ParamsProbed:
                Path(os.environ["UVFA_PARAMS_PROBE"]).write_text(json.dumps(params_read()))
                return
        if os.environ.get("UVFA_PARAMS_PROBE"):
            raise ConfigError("the stage never called _common.params_done() after reading its params")
        if os.environ.get("DVC_STAGE"):
            check_contract(os.environ["DVC_STAGE"])
    except UvfaError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    except MemoryError:
        print("error: out of memory; lower the step or update counts in params.yaml", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        sys.exit(130)
