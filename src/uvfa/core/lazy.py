"""Packages whose public names load their module on first use (PEP 562), not when the package is imported.

A stage that needs one function of a package should not pay the imports of all its modules (scipy.sparse for
completion, pandas and pyarrow for Parquet, mcap, torch): at 0.3-1 s a package on a 2-core machine, that is much of
a small stage's time. A package lists each public name with the module that defines it; ``TYPE_CHECKING`` imports
in its ``__init__`` say the same to type checkers and readers.
"""

from __future__ import annotations

import importlib
import sys
from typing import Callable

__all__ = ["exports"]


def exports(package: str, names: dict[str, str]) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """(``__getattr__``, ``__dir__``) for ``package``, whose public name n is defined in ``package.names[n]``; a name
    is imported on its first lookup and then kept in the package's namespace."""

    def __getattr__(name: str):
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        setattr(sys.modules[package], name, value)  # later lookups skip __getattr__
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(names))

    return __getattr__, __dir__
