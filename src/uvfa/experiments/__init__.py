"""The experiments of the paper's figures, one module per family: completion (Figs. 5-6, tabular completion),
four_rooms (Figs. 3, 4, 7, 8), lavaworld (Figs. 2, 3, 7, 9, 13), bootstrap (Figs. 11-12, supplement D) and pacman
(section 5.2); registry holds the one table of sweeps.
"""

from __future__ import annotations

import importlib

__all__ = ["bootstrap", "completion", "four_rooms", "lavaworld", "pacman", "registry"]


def __getattr__(name: str):
    """The family modules load on first use (PEP 562): a stage that needs one family does not load, and so does not
    depend on, the others (its DVC deps are the modules it really runs)."""
    if name in __all__:
        return importlib.import_module(f"uvfa.experiments.{name}")
    raise AttributeError(f"module 'uvfa.experiments' has no attribute {name!r}")
