"""uvfa: Universal Value Function Approximators (Schaul, Horgan, Gregor & Silver, ICML 2015).

A pure library: every function takes arrays, typed configs (:mod:`uvfa.core.config`) and
seeded generators; nothing here reads ``params.yaml`` or global state, but :mod:`uvfa.pipeline`, the top layer,
which the DVC stages in ``stages/`` (the thin layer that reads params files) share.
"""

__version__ = "0.1.0"
