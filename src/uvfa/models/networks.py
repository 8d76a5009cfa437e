"""Input features and the two-stream UVFA Q(s, a, g) = h(phi(s, a), psi(g)) with h = dot product (section 3)."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from uvfa.core.errors import ConfigError


def cell_features(kind: str, cells: np.ndarray, height: int, width: int) -> np.ndarray:
    """Features of grid cells. cells: (K, 2) int (row, col). Returns float32:

    ``coords``: (K, 2), (row / (H - 1), col / (W - 1)) in [0, 1];
    ``onehot``: (K, H * W), a one-hot of the cell on the grid.
    """
    cells = np.asarray(cells, dtype=np.int64)
    if kind == "coords":
        scale = np.array([max(height - 1, 1), max(width - 1, 1)], dtype=np.float64)
        return (cells / scale).astype(np.float32)
    if kind == "onehot":
        out = np.zeros((len(cells), height * width), dtype=np.float32)
        out[np.arange(len(cells)), cells[:, 0] * width + cells[:, 1]] = 1.0
        return out
    raise ConfigError(f"features: must be one of coords, onehot, got {kind!r}")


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


class TwoStreamUVFA(nn.Module):
    """Two-stream UVFA: phi embeds (s, a), psi embeds g, Q(s, a, g) = phi(s, a) . psi(g) (Algorithm 1, line 25)."""

    def __init__(self, n_phi_in: int, n_psi_in: int, rank: int, hidden: int = 128):
        super().__init__()
        self.phi = MLP(n_phi_in, rank, hidden)
        self.psi = MLP(n_psi_in, rank, hidden)

    def forward(self, x_phi: torch.Tensor, x_psi: torch.Tensor) -> torch.Tensor:
        """x_phi: (B, F_phi), x_psi: (B, F_psi) paired rows. Returns (B,)."""
        return (self.phi(x_phi) * self.psi(x_psi)).sum(dim=-1)

    def q_table(self, x_phi: torch.Tensor, x_psi: torch.Tensor) -> torch.Tensor:
        """All pairs: x_phi (K, F_phi), x_psi (G, F_psi). Returns (G, K) = psi(g) . phi(k)."""
        return self.psi(x_psi) @ self.phi(x_phi).T


def resolve_device(name: str, param: str) -> torch.device:
    """``cpu`` or ``cuda``; asking for cuda on a machine without it is a ConfigError naming ``param``."""
    if name == "cpu":
        return torch.device("cpu")
    if name == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError(f"{param}: 'cuda' was asked for but no CUDA device is available here; use cpu")
        return torch.device("cuda")
    raise ConfigError(f"{param}: must be one of cpu, cuda, got {name!r}")
