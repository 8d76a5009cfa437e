"""Input features, the MLP of supplement B, seeded initialisation and devices: the parts every UVFA
architecture (uvfa.models.architectures) and demon network is built from."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from uvfa.core.errors import ConfigError


def state_action_features(state_features: np.ndarray, action: np.ndarray, n_actions: int) -> np.ndarray:
    """phi's input: state features (K, F) joined with a one-hot of the action (K,). Returns (K, F + A)."""
    onehot = np.eye(n_actions, dtype=np.float32)[np.asarray(action, dtype=np.int64)]
    return np.concatenate([state_features.astype(np.float32), onehot], axis=1)


class MLP(nn.Sequential):
    """in -> hidden -> ReLU -> hidden -> ReLU -> out (supplement B: two hidden layers of 128 ReLU)."""

    def __init__(self, n_in: int, n_out: int, hidden: int = 128):
        super().__init__(
            nn.Linear(n_in, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, n_out)
        )


def init_(module: nn.Module, generator: torch.Generator) -> nn.Module:
    """Re-initialise every Linear as torch's default does (U(-1/sqrt(fan_in), 1/sqrt(fan_in))), from ``generator``."""
    with torch.no_grad():
        for layer in module.modules():
            if isinstance(layer, nn.Linear):
                bound = 1.0 / float(np.sqrt(layer.in_features))
                layer.weight.uniform_(-bound, bound, generator=generator)
                layer.bias.uniform_(-bound, bound, generator=generator)
    return module


def resolve_device(name: str, param: str) -> torch.device:
    """``cpu`` or ``cuda``; asking for cuda on a machine without it is a ConfigError naming ``param``."""
    if name == "cpu":
        return torch.device("cpu")
    if name == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError(f"{param}: 'cuda' was asked for but no CUDA device is available here; use cpu")
        return torch.device("cuda")
    raise ConfigError(f"{param}: must be one of cpu, cuda, got {name!r}")
