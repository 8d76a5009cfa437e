"""The two streams of the Ms Pacman UVFA (section 5.2, supplement C): psi over a pellet's position and a conv phi
over the frames; Q(s, a, g) = phi(s, a) . psi(g) (h = dot). They are fitted by :mod:`uvfa.learn.pacman`.
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["ConvPhi", "PsiMLP"]


class PsiMLP(nn.Sequential):
    """psi(g): (B, 2) normalised pellet (x, y) -> (B, n); ``layers`` hidden layers of ``hidden`` ReLU (supplement C: 4 x 100)."""

    def __init__(self, rank: int, hidden: int = 100, layers: int = 4, n_in: int = 2):
        mods: list[nn.Module] = []
        width = n_in
        for _ in range(layers):
            mods += [nn.Linear(width, hidden), nn.ReLU()]
            width = hidden
        super().__init__(*mods, nn.Linear(width, rank))


class ConvPhi(nn.Module):
    """phi(s, a): ``torso`` over the observations (B, ...) -> (B, n_features), then Linear(n_features, n * A); the
    action's n columns are phi(s, a). forward(x, a) -> (B, n); all_actions(x) -> (B, A, n).

    The Ms Pacman pipeline's torso is the DQN torso over (B, 4, 84, 84) uint8 frames
    (:func:`uvfa.learn.pacman.conv_phi`).
    """

    def __init__(self, torso: nn.Module, n_features: int, rank: int, n_actions: int):
        super().__init__()
        self.rank, self.n_actions = int(rank), int(n_actions)
        self.torso = torso
        self.head = nn.Linear(n_features, self.rank * self.n_actions)

    def all_actions(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.torso(x)).view(-1, self.n_actions, self.rank)

    def forward(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        out = self.all_actions(x)
        return out.gather(1, a.view(-1, 1, 1).expand(-1, 1, self.rank)).squeeze(1)
