"""The experiments of the paper's figures, one module per protocol, each taking any registered world:
curves (Fig. 3, supervised two-stage and end-to-end learning curves), interpolation (Fig. 7), extrapolation
(Fig. 8), factors (Figs. 2 and 4, the factors of the ground truth), completion (Figs. 5, 6 and 13, tabular
completion), horde (Fig. 9, Algorithm 1 end to end), bootstrapping (Fig. 11, direct bootstrapping), transfer
(Fig. 12), reachability (supplement D) and pacman (section 5.2); common holds what they share and registry the one
table of sweeps and single runs.
"""

from __future__ import annotations

import importlib

__all__ = [
    "bootstrapping",
    "common",
    "completion",
    "curves",
    "extrapolation",
    "factors",
    "horde",
    "interpolation",
    "pacman",
    "reachability",
    "registry",
    "transfer",
]


def __getattr__(name: str):
    """The protocol modules load on first use (PEP 562): a stage that needs one protocol does not load, and so does
    not depend on, the others (its DVC deps are the modules it really runs)."""
    if name in __all__:
        return importlib.import_module(f"uvfa.experiments.{name}")
    raise AttributeError(f"module 'uvfa.experiments' has no attribute {name!r}")
