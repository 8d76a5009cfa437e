"""Networks: input features, MLPs, the UVFA architectures of section 3 (concatenated, two-stream, symmetric), the
reachability models of supplement D and the two streams of the Ms Pacman UVFA (section 5.2).
"""

from __future__ import annotations

from uvfa.models.architectures import (
    ARCHS,
    FORMS,
    HS,
    TWO_STREAM_ARCHS,
    UVFA,
    ConcatUVFA,
    PartiallySymmetricUVFA,
    SymmetricUVFA,
    TwoStreamBase,
    build_uvfa,
    h_distance,
    h_dot,
    parameter_groups,
)
from uvfa.models.networks import MLP, init_, resolve_device, state_action_features
from uvfa.models.pacman import ConvPhi, PsiMLP
from uvfa.models.reachability import DISTANCES, ReachabilityUVFA, build_model, build_reachability
from uvfa.models.state import load_state, save_state

__all__ = [
    "ARCHS",
    "ConcatUVFA",
    "ConvPhi",
    "DISTANCES",
    "FORMS",
    "HS",
    "MLP",
    "PartiallySymmetricUVFA",
    "PsiMLP",
    "ReachabilityUVFA",
    "SymmetricUVFA",
    "TWO_STREAM_ARCHS",
    "TwoStreamBase",
    "UVFA",
    "build_model",
    "build_reachability",
    "build_uvfa",
    "h_distance",
    "h_dot",
    "init_",
    "load_state",
    "parameter_groups",
    "resolve_device",
    "save_state",
    "state_action_features",
]
