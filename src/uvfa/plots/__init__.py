"""Figures (PNG with labelled axes and colour bars; deterministic bytes), one module per family plus the main
pipeline's figures in :mod:`uvfa.plots.pipeline`.
"""

from __future__ import annotations

from uvfa.plots import bootstrap, four_rooms, lavaworld, pacman, pipeline

__all__ = [
    "bootstrap",
    "four_rooms",
    "lavaworld",
    "pacman",
    "pipeline",
]
