"""uvfa: Universal Value Function Approximators (Schaul, Horgan, Gregor & Silver, ICML 2015).

A pure library: every function takes arrays, typed configs (:mod:`uvfa.core.config`) and
seeded generators; nothing here reads ``params.yaml`` or global state. The DVC stages
in ``stages/`` are the thin layer that does.
"""

__version__ = "0.1.0"
