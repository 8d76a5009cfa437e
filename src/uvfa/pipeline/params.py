"""The one place that reads params files: a file checked whole against its sections, and what a stage read of it.

:func:`load_params` refuses an unknown section or key (naming the nearest valid one) before any work;
:meth:`Params.config` builds each section's typed config through :func:`uvfa.core.config.from_mapping`, the one
path from a mapping to a config, and records every ``section.key`` it stands for, so that the DVC contract
(:mod:`uvfa.pipeline.contract`) can compare what a stage read with what its ``dvc.yaml`` entry lists.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any, Mapping

import yaml

from uvfa.core.config import SECTIONS, check_keys, from_mapping, nearest
from uvfa.core.errors import ConfigError

__all__ = ["LOADED", "Params", "ParamsProbed", "as_dict", "check_file", "load_params", "params_done", "params_read"]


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
            check_keys(self.schema[section], section, values)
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


#: Every params file this process loaded, in order (what :func:`params_read` and the contract check report).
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

    With ``UVFA_PARAMS_PROBE`` set (tests/test_dvc_contract.py), the stage stops here and its run wrapper
    (``stages/_common.py``) reports what it read, so the contract test learns each stage's params without running
    its work.
    """
    if os.environ.get("UVFA_PARAMS_PROBE"):
        raise ParamsProbed()


def params_read() -> dict[str, list[str]]:
    """params file -> the sorted ``section.key`` names this process read (a file checked whole but none of whose
    params were read, by :func:`check_file`, is left out: its stage lists no params)."""
    read: dict[str, set[str]] = {}
    for params in LOADED:
        read.setdefault(params.path, set()).update(params.read)
    return {path: sorted(keys) for path, keys in read.items() if keys}


def check_file(path: str | Path, schema: Mapping[str, type]) -> str:
    """Check a params file whole against ``schema`` (section -> config dataclass): every top-level section known,
    every key of it known (naming the nearest valid one), every value valid as the stages that read it validate it.
    Records no param as read (the check_params stages depend on the whole file instead). Returns a one-line
    summary."""
    from uvfa.core.config import from_mapping

    params = load_params(path, schema)
    params_done()
    for section, values in params.raw.items():
        from_mapping(schema[section], section, values)
    return f"{path}: {len(params.raw)} sections valid ({', '.join(params.raw)})"


def as_dict(cfg) -> dict:
    """A config's fields as a plain dict (what the artefacts' provenance records)."""
    return dataclasses.asdict(cfg)
