"""Reachability embeddings (supplement D): UVFAs with h = gamma ** D(phi(s), psi(g)), G = S.

With goals that are states, V*_g(s) ~ gamma ** (steps from s to g), so a learned distance D
between embeddings gives the value (in (0, 1], exactly 1 at D = 0):

    D_S(s, g) = ||phi(s) - psi(g)||_2                              symmetric distance
    D_A(s, g) = ||sigmoid(psi_1(g)) * (phi(s) - psi_2(g))||_2     asymmetric: psi(g) = [psi_1, psi_2]
                                                                   (2n outputs), a per-goal weighting

Settings (supplement D): V with shared embeddings (phi = psi, one network), V without sharing,
and Q (phi embeds (s, a) as A heads, as in :mod:`uvfa.models.architectures`). With D_A and sharing, one
network f (F -> 2n) gives psi(g) = f(g) and phi(s) = f(s)[n:] (= psi_2(s)), so a state is its own
goal at distance 0 as with D_S. V models are trained by V-only bootstrapping with a model
(uvfa.learn.bootstrap.train_bootstrap with next_state_table), Q models by Equation 1.

:data:`MODELS` names the five settings of the figD experiment.
"""

from __future__ import annotations

import math

import torch

from uvfa.models.architectures import UVFA
from uvfa.models.networks import MLP, init_

DISTANCES = ("symmetric", "asymmetric")

#: figD's model names -> (distance, form, shared). The shared ones are supplement D's D_S with phi = psi and D_A
#: with phi = psi_2 ("the two halves of g's embedding"), where every state is its own goal at distance 0; the
#: unshared ones are the ablation (two networks whose embedding clouds need not meet).
MODELS: dict[str, tuple[str, str, bool]] = {
    "ds_shared": ("symmetric", "V", True),
    "da_shared": ("asymmetric", "V", True),
    "ds_unshared": ("symmetric", "V", False),
    "da_unshared": ("asymmetric", "V", False),
    "q": ("symmetric", "Q", False),
}


class ReachabilityUVFA(UVFA):
    """V(s, g) or Q(s, a, g) = gamma ** D(phi(s[, a]), psi(g)) (supplement D).

    Same interface as every UVFA: forward(x_s (B, F), x_g (B, F)) -> (B,) or (B, A);
    table(x_s (K, F), x_g (G, F)) -> (G, K) or (G, K, A). embed_state -> (K, n) or (K, A, n);
    embed_goal -> (G, n) for D_S, (G, 2n) for D_A ([psi_1, psi_2]). ``phi`` and ``psi`` are the
    same module object when ``shared`` (for D_A shared, phi takes the second half of its output).
    """

    def __init__(
        self,
        distance: str,
        form: str,
        shared: bool,
        n_state_in: int,
        n_goal_in: int,
        n_actions: int,
        rank: int,
        hidden: int,
        gamma: float,
    ):
        super().__init__()
        self._describe("reachability", form, "distance", n_state_in, n_goal_in, n_actions, rank, gamma)
        self.distance, self.shared = distance, shared
        goal_out = rank if distance == "symmetric" else 2 * rank
        self.psi = MLP(n_goal_in, goal_out, hidden)
        # shared: one module under both names (parameters() counts it once)
        self.phi = self.psi if shared else MLP(n_state_in, self.n_out * rank, hidden)

    def embed_state(self, x_s: torch.Tensor) -> torch.Tensor:
        """phi: (K, F_s) -> (K, n) for V, (K, A, n) for Q."""
        if x_s.ndim != 2 or x_s.shape[1] != self.n_state_in:
            raise ValueError(f"x_s must be (rows, {self.n_state_in}) state features, got shape {tuple(x_s.shape)}")
        e = self.phi(x_s)
        if self.shared:
            return e if self.distance == "symmetric" else e[:, self.rank :]
        return e if self.form == "V" else e.reshape(x_s.shape[0], self.n_actions, self.rank)

    def embed_goal(self, x_g: torch.Tensor) -> torch.Tensor:
        """psi: (G, F_g) -> (G, n) (D_S) or (G, 2n) = [psi_1, psi_2] (D_A)."""
        if x_g.ndim != 2 or x_g.shape[1] != self.n_goal_in:
            raise ValueError(f"x_g must be (rows, {self.n_goal_in}) goal features, got shape {tuple(x_g.shape)}")
        return self.psi(x_g)

    def dist(self, e_s: torch.Tensor, e_g: torch.Tensor) -> torch.Tensor:
        """D over the last axis, broadcasting the others; e_g has n (D_S) or 2n (D_A) entries."""
        if self.distance == "symmetric":
            return torch.linalg.vector_norm(e_s - e_g, dim=-1)
        weight, centre = torch.sigmoid(e_g[..., : self.rank]), e_g[..., self.rank :]
        return torch.linalg.vector_norm(weight * (e_s - centre), dim=-1)

    def value(self, d: torch.Tensor) -> torch.Tensor:
        """gamma ** d, in (0, 1] (clamped at the smallest normal float, as h_distance)."""
        return torch.exp(d * math.log(self.gamma)).clamp_min(torch.finfo(d.dtype).tiny)

    def forward(self, x_s: torch.Tensor, x_g: torch.Tensor) -> torch.Tensor:
        self._check_inputs(x_s, x_g, paired=True)
        e_s, e_g = self.embed_state(x_s), self.embed_goal(x_g)
        return self.value(self.dist(e_s, e_g if self.form == "V" else e_g[:, None, :]))

    def combine_table(self, e_s: torch.Tensor, e_g: torch.Tensor) -> torch.Tensor:
        """h on all pairs of embeddings: e_s (K, n) or (K, A, n), e_g (G, n | 2n) -> (G, K) or (G, K, A)."""
        if self.form == "V":
            return self.value(self.dist(e_s[None, :, :], e_g[:, None, :]))
        return self.value(self.dist(e_s[None, :, :, :], e_g[:, None, None, :]))

    def table(self, x_s: torch.Tensor, x_g: torch.Tensor) -> torch.Tensor:
        """All pairs, [g, k] (K + G network passes)."""
        self._check_inputs(x_s, x_g, paired=False)
        return self.combine_table(self.embed_state(x_s), self.embed_goal(x_g))


def build_reachability(
    distance: str,
    form: str,
    shared: bool,
    n_state_in: int,
    n_goal_in: int,
    n_actions: int | None,
    rank: int,
    hidden: int = 128,
    gamma: float = 0.9,
    generator: torch.Generator | None = None,
) -> ReachabilityUVFA:
    """A supplement D model; parameters drawn from ``generator`` (default seeded with 0).

    distance: 'symmetric' (D_S) or 'asymmetric' (D_A); form 'V' or 'Q'; shared: phi = psi (V
    only, and states and goals must have the same features). Bad combinations: ValueError.
    """
    if distance not in DISTANCES:
        raise ValueError(f"distance must be one of {', '.join(DISTANCES)}, got {distance!r}")
    if form not in ("V", "Q"):
        raise ValueError(f"form must be V or Q, got {form!r}")
    for name, v in (("n_state_in", n_state_in), ("n_goal_in", n_goal_in), ("rank", rank), ("hidden", hidden)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name} must be a positive integer, got {v!r}")
    if form == "Q" and (isinstance(n_actions, bool) or not isinstance(n_actions, int) or n_actions < 1):
        raise ValueError(f"n_actions must be a positive integer for form Q, got {n_actions!r}")
    if not (isinstance(gamma, (int, float)) and 0.0 < gamma < 1.0):
        raise ValueError(f"gamma must lie in (0, 1), got {gamma!r}")
    if shared and form == "Q":
        raise ValueError("shared embeddings (phi = psi) need form V: in form Q phi embeds (s, a), psi embeds g")
    if shared and n_state_in != n_goal_in:
        raise ValueError(
            f"shared embeddings need goals with the state features: n_state_in = {n_state_in} "
            f"!= n_goal_in = {n_goal_in}"
        )
    model = ReachabilityUVFA(
        distance, form, bool(shared), n_state_in, n_goal_in, n_actions or 1, rank, hidden, float(gamma)
    )
    return init_(model, generator if generator is not None else torch.Generator().manual_seed(0))


def build_model(
    name: str,
    n_features: int,
    n_actions: int,
    rank: int,
    hidden: int = 128,
    gamma: float = 0.9,
    generator: torch.Generator | None = None,
    n_goal_features: int | None = None,
) -> ReachabilityUVFA:
    """One of :data:`MODELS` by name: states with ``n_features`` inputs, goals with ``n_goal_features`` (None: the
    same, G = S; a shared model, phi = psi, needs them equal)."""
    if name not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}, got {name!r}")
    distance, form, shared = MODELS[name]
    n_goal = n_features if n_goal_features is None else n_goal_features
    return build_reachability(distance, form, shared, n_features, n_goal, n_actions, rank, hidden, gamma, generator)
