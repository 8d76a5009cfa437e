"""Figures (PNG with labelled axes and colour bars; deterministic bytes), one module per family plus the main
pipeline's figures in :mod:`uvfa.plots.pipeline`.
"""

from __future__ import annotations

import importlib

__all__ = ["bootstrap", "four_rooms", "lavaworld", "pacman", "pipeline"]


def __getattr__(name: str):
    """The family modules load on first use (PEP 562): a stage that needs one family does not load, and so does not
    depend on, the others (its DVC deps are the modules it really runs)."""
    if name in __all__:
        return importlib.import_module(f"uvfa.plots.{name}")
    raise AttributeError(f"module 'uvfa.plots' has no attribute {name!r}")
