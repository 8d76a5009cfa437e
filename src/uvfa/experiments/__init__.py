"""The experiments of the paper's figures, one module per family: four_rooms (Figs. 2-8), lavaworld
(Figs. 7, 9, 13), bootstrap (Figs. 11-12, supplement D) and pacman (section 6).
"""

from __future__ import annotations

from uvfa.experiments import bootstrap, four_rooms, lavaworld, pacman

__all__ = [
    "bootstrap",
    "four_rooms",
    "lavaworld",
    "pacman",
]
